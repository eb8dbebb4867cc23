from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[2] / "docs" / "notebooks" / "02_finetune.ipynb"


@pytest.mark.slow
def test_finetune_notebook_runs(tmp_path, monkeypatch):
    pytest.importorskip("pybullet")
    monkeypatch.setenv("PIGNAV_NB_STEPS", "3")
    monkeypatch.setenv("PIGNAV_NB_TRAJ", "3")
    monkeypatch.setenv("PIGNAV_NB_EPISODES", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "before" in text and "after" in text and "SR" in text
