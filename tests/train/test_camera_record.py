"""`pignav train` records the camera its data was recorded with (``provenance["camera"]``), so that the demo can
render the camera a checkpoint was trained for."""

import json

from pignav_sdk import PigNavConfig
from pignav_sdk.checkpoint import load_checkpoint
from pignav_sdk.train import TrainConfig, train
from pignav_sdk.train.dataset import data_camera

TINY = PigNavConfig(size="custom", width=32, depth=2, num_heads=2, image_size=32, patch_size=8, head_hidden=32)
WIDE = {"image_size": 96, "hfov_deg": 120.0, "height_m": 0.55, "forward_m": 0.0, "near_m": 0.05, "far_m": 30.0,
        "renderer": "ER_TINY_RENDERER", "frame": "x forward, y left, z up"}


def _with_camera(root, camera):
    meta = json.loads((root / "dataset.json").read_text())
    if camera is not None:
        meta["camera"] = camera
    (root / "dataset.json").write_text(json.dumps(meta))
    return root


def _cfg(data, out, **kw):
    return TrainConfig(data=[str(d) for d in data], out=str(out), epochs=1, batch_size=8, lr=1e-3, warmup_steps=1,
                       val_fraction=0.0, bf16="off", save_every=1000, max_steps=1, **kw)  # fmt: skip


def test_data_camera_agreement(tmp_path, make_gnm_dataset):
    a = _with_camera(make_gnm_dataset(tmp_path / "a", num_traj=2), WIDE)
    b = _with_camera(make_gnm_dataset(tmp_path / "b", num_traj=2), {**WIDE, "image_size": 128})  # size ignored
    plain = make_gnm_dataset(tmp_path / "plain", num_traj=2)  # no camera in its sidecar: skipped
    camera, found = data_camera([a, f"{b}:0.25", plain])
    assert camera == {k: v for k, v in WIDE.items() if k != "image_size"} and len(found) == 1
    other = _with_camera(make_gnm_dataset(tmp_path / "other", num_traj=2), {**WIDE, "hfov_deg": 90.0})
    camera, found = data_camera([a, other])
    assert camera is None and len(found) == 2
    assert data_camera([plain]) == (None, [])


def test_checkpoint_records_the_data_camera(tmp_path, make_gnm_dataset):
    data = _with_camera(make_gnm_dataset(tmp_path / "data", num_traj=3), WIDE)
    out = train(_cfg([data], tmp_path / "run"), TINY, progress=False)
    camera = load_checkpoint(out).provenance["camera"]
    assert camera["hfov_deg"] == 120.0 and camera["forward_m"] == 0.0 and "image_size" not in camera
    # fine-tuning on data that declares no camera keeps the init's
    plain = make_gnm_dataset(tmp_path / "plain", num_traj=3)
    ft = train(_cfg([plain], tmp_path / "ft", init=str(out)), None, progress=False)
    assert load_checkpoint(ft).provenance["camera"] == camera


def test_mixed_cameras_record_none(tmp_path, capsys, make_gnm_dataset):
    a = _with_camera(make_gnm_dataset(tmp_path / "a", num_traj=3), WIDE)
    b = _with_camera(make_gnm_dataset(tmp_path / "b", num_traj=3, seed=1), {**WIDE, "hfov_deg": 90.0})
    out = train(_cfg([a, b], tmp_path / "run"), TINY, progress=False)
    prov = load_checkpoint(out).provenance
    assert "camera" not in prov and len(prov["data_cameras"]) == 2
    assert "2 different cameras" in capsys.readouterr().err


def test_no_camera_anywhere(tmp_path, make_gnm_dataset):
    data = make_gnm_dataset(tmp_path / "data", num_traj=3)
    out = train(_cfg([data], tmp_path / "run"), TINY, progress=False)
    assert "camera" not in load_checkpoint(out).provenance
