"""The docs notebooks run top to bottom (in a fresh kernel, in a temporary directory, Agg backend)."""

import json
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[2] / "docs" / "notebooks"
QUICKSTART = NOTEBOOKS / "01_quickstart.ipynb"


def test_committed_quickstart_has_no_outputs():
    nb = json.loads(QUICKSTART.read_text())
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [] and cell["execution_count"] is None, "clear the notebook's outputs"


def _text_outputs(nb) -> str:
    parts = []
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            if output.get("output_type") == "stream":
                parts.append(output["text"])
            elif "data" in output and "text/plain" in output["data"]:
                parts.append(output["data"]["text/plain"])
    return "\n".join(parts)


def test_quickstart_runs_top_to_bottom(tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")  # the kernel inherits the environment
    nb = nbformat.read(QUICKSTART, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    start = time.monotonic()
    client.execute()  # raises CellExecutionError, with the cell and traceback, if any cell fails
    elapsed = time.monotonic() - start
    text = _text_outputs(nb)
    assert "waypoints      (10, 3)" in text and "distance       metres" in text
    assert "Policy(size='tiny', image_size=96" in text
    assert "batched waypoints: (2, 10, 3)" in text
    assert "linear " in text and " rad/s" in text
    assert list(tmp_path.iterdir()) == []  # it cleans up after itself
    assert elapsed < 120, f"the quickstart took {elapsed:.0f} s"
