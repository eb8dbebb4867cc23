"""ONNX export: onnxruntime reproduces torch, the batch axis is dynamic, metadata, CLI, missing extra."""

import sys

import numpy as np
import pytest
import torch

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from pignav_sdk.cli import main  # noqa: E402
from pignav_sdk.export import ExportError, export_metadata, export_onnx, onnx_session  # noqa: E402

#: onnxruntime vs torch, float32, normalised units (outputs are O(1) for the lively model).
ATOL = 1e-4


@pytest.mark.parametrize("changes", [{"fusion": "early"}, {"fusion": "late"}, {"goal_embed": "pair"}])
def test_onnx_matches_torch_at_other_batch_sizes(lively_policy, random_image, tmp_path, changes):
    policy = lively_policy(**changes)
    report = export_onnx(policy, tmp_path / "m.onnx")
    assert report.path.is_file() and report.outputs == policy.config.heads
    assert report.max_abs_diff is not None and report.max_abs_diff < ATOL
    session = onnx_session(report.path, threads=1)
    for B in (1, 5):
        obs, _ = policy.preprocess([random_image(i) for i in range(B)])
        goal, _ = policy.preprocess([random_image(10 + i) for i in range(B)])
        expected = policy.predict_normalized(obs, goal)
        got = session.run(None, {"obs": obs.numpy(), "goal": goal.numpy()})
        for name, value in zip(report.outputs, got, strict=True):
            assert value.shape == tuple(expected[name].shape)
            np.testing.assert_allclose(value, expected[name].numpy(), atol=ATOL, rtol=1e-3)
        assert np.abs(expected["waypoints"].numpy()).max() > 0.1  # not trivially small


def test_metadata_carries_config_and_spacing(lively_policy, tmp_path):
    policy = lively_policy(metric_waypoint_spacing=0.4)
    export_onnx(policy, tmp_path / "m.onnx", check=False)
    meta = export_metadata(tmp_path / "m.onnx")
    assert float(meta["metric_waypoint_spacing"]) == 0.4
    assert meta["pignav_config"] == policy.config.to_dict()


def test_export_leaves_policy_untouched(lively_policy, tmp_path):
    policy = lively_policy()
    before = {k: v.clone() for k, v in policy.model.state_dict().items()}
    export_onnx(policy, tmp_path / "m.onnx")
    assert not policy.model.training
    for k, v in policy.model.state_dict().items():
        assert torch.equal(v, before[k]) and v.device.type == "cpu", k


def test_cli_export(lively_policy, tmp_path, capsys):
    lively_policy().save_pretrained(tmp_path / "ckpt")
    assert main(["export", "--onnx", str(tmp_path / "out" / "m.onnx"), "--model", str(tmp_path / "ckpt")]) == 0
    out = capsys.readouterr().out
    assert "matches torch" in out and (tmp_path / "out" / "m.onnx").is_file()


def test_cli_export_random_preset_with_pair_embedding(tmp_path, capsys):
    """A size preset with random weights takes the shape options, --goal-embed pair included; a checkpoint refuses
    them with a message that says why."""
    out = tmp_path / "pair.onnx"
    args = ["export", "--onnx", str(out), "--size", "tiny", "--image-size", "32", "--patch-size", "8", "--depth", "1",
            "--goal-embed", "pair"]  # fmt: skip
    assert main(args) == 0
    assert "matches torch" in capsys.readouterr().out
    config = export_metadata(out)["pignav_config"]
    assert config["goal_embed"] == "pair" and config["depth"] == 1 and config["patch_size"] == 8
    assert main(["export", "--onnx", str(out), "--model", "pignav-sim", "--goal-embed", "pair"]) == 2
    assert "only change a size preset" in capsys.readouterr().err


def test_missing_extra_names_it(lively_policy, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "onnx", None)  # import onnx -> ImportError
    with pytest.raises(ExportError, match=r"pignav-sdk\[onnx\]"):
        export_onnx(lively_policy(), tmp_path / "m.onnx")
