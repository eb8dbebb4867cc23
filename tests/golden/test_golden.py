"""Bundled checkpoints load by name and reproduce their recorded outputs (editable and wheel installs)."""

import json
import shutil
import subprocess
import sys
import textwrap
import venv
from pathlib import Path

import numpy as np
import pytest

from pignav_sdk import Policy, list_pretrained

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
NAMES = sorted(p.stem for p in HERE.glob("*.npz"))


def test_every_bundled_checkpoint_has_a_golden_file():
    assert sorted(list_pretrained()) == NAMES, "run `python tests/golden/make_golden.py` after bundling"


@pytest.mark.parametrize("name", NAMES)
def test_golden_outputs(name):
    g = np.load(HERE / f"{name}.npz")
    policy = Policy.from_pretrained(name)
    assert policy.provenance["sha256"] == str(g["sha256"])
    out = policy.step(g["obs"], g["goal"])
    np.testing.assert_allclose(out.waypoints, g["waypoints"], atol=1e-5)
    np.testing.assert_allclose(out.relative_pose, g["relative_pose"], atol=1e-5)
    np.testing.assert_allclose(out.global_path, g["global_path"], atol=1e-5)
    assert out.distance == pytest.approx(float(g["distance"]), abs=1e-5)


@pytest.mark.slow
def test_bundled_checkpoints_from_a_wheel_install(tmp_path):
    """Build a wheel, install it (no deps) into a fresh venv and load every bundled checkpoint by name there."""
    if not NAMES:
        pytest.skip("no bundled checkpoint")
    # build from a copy of the tracked files only: a stale build/ or data/ folder must not leak in
    src = tmp_path / "src"
    files = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True).stdout
    for rel in filter(None, files.decode().split("\0")):
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, src / rel)
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(src)],
                   check=True)
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=True, with_pip=True)
    py = env_dir / "bin" / "python"
    wheel = next(wheels.glob("pignav_sdk-*.whl"))
    subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "-q", "--force-reinstall", str(wheel)], check=True)
    script = textwrap.dedent(f"""
        import json, numpy as np, pignav_sdk
        from pignav_sdk import Policy, list_pretrained
        res = {{"file": pignav_sdk.__file__, "names": list_pretrained(), "ok": {{}}}}
        for name in {NAMES!r}:
            g = np.load({str(HERE)!r} + f"/{{name}}.npz")
            out = Policy.from_pretrained(name).step(g["obs"], g["goal"])
            res["ok"][name] = bool(np.allclose(out.waypoints, g["waypoints"], atol=1e-5))
        print(json.dumps(res))
    """)
    run = subprocess.run([str(py), "-c", script], cwd=tmp_path, capture_output=True, text=True, check=True)
    res = json.loads(run.stdout.strip().splitlines()[-1])
    assert str(env_dir) in res["file"], f"imported the repo, not the wheel: {res['file']}"
    assert sorted(res["names"]) == NAMES
    assert all(res["ok"].values()), res
