import json
import subprocess
import sys

import pytest

from pignav_sdk import Policy
from pignav_sdk.cli import main


@pytest.fixture
def ckpt(tmp_path, tiny_config):
    policy = Policy.from_config(tiny_config(fusion="late"), seed=0)
    policy.save_pretrained(tmp_path / "ckpt", provenance={"note": "cli test"})
    return tmp_path / "ckpt", policy


def test_info_prints_hash_check_and_parameter_count(ckpt, capsys):
    path, policy = ckpt
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    sha = json.loads((path / "config.json").read_text())["weights"]["sha256"]
    assert f"sha256       {sha}  (verified)" in out
    assert f"parameters   {policy.model.num_parameters():,}" in out
    assert "fusion=late" in out and "32x32 px, patch 8" in out and "spacing 0.25 m/unit" in out
    assert '"note": "cli test"' in out


def test_info_json(ckpt, capsys):
    path, policy = ckpt
    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["sha256_verified"] is True
    assert info["num_parameters"] == policy.model.num_parameters()
    assert info["config"] == policy.config.to_dict()


@pytest.mark.parametrize("problem", ["missing", "hash", "not a checkpoint"])
def test_info_errors_exit_2_with_one_line(tmp_path, ckpt, capsys, problem):
    path, _ = ckpt
    if problem == "missing":
        target, words = tmp_path / "nope", "no checkpoint directory or bundled checkpoint"
    elif problem == "hash":
        weights = path / "model.safetensors"
        weights.write_bytes(weights.read_bytes()[:-8])
        target, words = path, "sha256"
    else:
        (tmp_path / "x.pth").write_bytes(b"\x80\x02}q\x00.")
        target, words = tmp_path / "x.pth", "never unpickles"
    assert main(["info", str(target)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pignav info: error: ") and words in lines[0]


def test_info_on_a_bad_path_in_a_subprocess_has_no_traceback(tmp_path):
    cmd = [sys.executable, "-m", "pignav_sdk.cli", "info", str(tmp_path / "nope")]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert result.stderr.count("\n") == 1 and "pignav info: error:" in result.stderr


def test_list(capsys, monkeypatch, tmp_path, tiny_config):
    import pignav_sdk.checkpoint as ckpt_mod

    monkeypatch.setattr(ckpt_mod, "bundled_dir", lambda: tmp_path)
    assert main(["list"]) == 0
    assert "no bundled checkpoints" in capsys.readouterr().out
    Policy.from_config(tiny_config(), seed=0).save_pretrained(tmp_path / "pignav-x")
    assert main(["list"]) == 0
    assert capsys.readouterr().out.strip() == "pignav-x"


def test_info_names_the_camera_the_checkpoint_was_trained_through(tmp_path, tiny_config, capsys):
    policy = Policy.from_config(tiny_config(), seed=0)
    policy.save_pretrained(tmp_path / "rear", provenance={"camera": {"hfov_deg": 120.0, "forward_m": -0.35,
                                                                     "height_m": 0.55}})
    policy.save_pretrained(tmp_path / "plain")
    assert main(["info", str(tmp_path / "rear")]) == 0
    assert "camera       trained through 120 deg field of view, 0.35 m behind the robot's centre, 0.55 m up" in (
        capsys.readouterr().out)
    assert main(["info", str(tmp_path / "plain")]) == 0
    assert "camera       not recorded" in capsys.readouterr().out
