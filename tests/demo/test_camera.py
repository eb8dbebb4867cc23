"""The robot's camera as an option (--camera-hfov / --camera-forward / --camera-height): validated, recorded in
the data, and rendered for a checkpoint as it was trained (its provenance's camera)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from pignav_demo.benchmark import BenchmarkError, OraclePolicy, evaluate, policy_camera
from pignav_demo.datagen import DatagenConfig, DatagenError, generate_dataset
from pignav_demo.explore import map_cache_path
from pignav_demo.robot import CameraConfig, World, WorldError, resolve_camera

WIDE = dict(hfov_deg=120.0, forward_m=0.0, height_m=0.55)


class _Recorded:
    """A stand-in policy whose checkpoint recorded a camera (only `provenance` is read)."""

    def __init__(self, camera):
        self.provenance = {"camera": camera} if camera is not None else {}


def test_camera_config_validates_and_round_trips():
    for bad, match in ((dict(hfov_deg=5.0), "hfov_deg"), (dict(forward_m=0.9), "forward_m"),
                       (dict(height_m=0.0), "height_m")):  # fmt: skip
        with pytest.raises(WorldError, match=match):
            CameraConfig(**bad)
    cam = CameraConfig(image_size=64, **WIDE)
    assert CameraConfig.from_dict(cam.to_dict()) == cam
    assert CameraConfig.from_dict(cam.to_dict(), image_size=96) == CameraConfig(image_size=96, **WIDE)
    assert cam.mount() == WIDE
    with pytest.raises(WorldError, match="JSON object"):
        CameraConfig.from_dict("wide")


def test_resolve_camera_prefers_the_record_and_warns_on_overrides():
    std, warnings = resolve_camera(None, 96)
    assert std == CameraConfig() and warnings == []
    wide, warnings = resolve_camera(CameraConfig(**WIDE).to_dict(), 48)
    assert wide == CameraConfig(image_size=48, **WIDE) and warnings == []
    forced, warnings = resolve_camera(CameraConfig(**WIDE).to_dict(), 48, hfov_deg=90.0)
    assert forced.hfov_deg == 90.0 and forced.forward_m == 0.0
    assert len(warnings) == 1 and "hfov_deg" in warnings[0] and "120" in warnings[0]
    # no record: an override is simply the camera asked for
    assert resolve_camera(None, 96, forward_m=0.0) == (CameraConfig(forward_m=0.0), [])
    assert policy_camera(_Recorded(CameraConfig(**WIDE).to_dict()), 96)[0] == CameraConfig(**WIDE)
    assert policy_camera(OraclePolicy(), 96)[0] == CameraConfig()
    with pytest.raises(BenchmarkError, match="--camera-hfov"):
        policy_camera(OraclePolicy(), 96, hfov_deg=200.0)


def test_datagen_records_and_renders_its_camera(tmp_path):
    kw = dict(scenes=[0], trajectories=1, image_size=32, seed=3, max_length_m=4.0, write_npy=False)
    generate_dataset(DatagenConfig(out=str(tmp_path / "std"), **kw), progress=False)
    generate_dataset(DatagenConfig(out=str(tmp_path / "wide"), camera_hfov_deg=120.0, camera_forward_m=0.0, **kw),
                     progress=False)  # fmt: skip
    std = json.loads((tmp_path / "std" / "dataset.json").read_text())["camera"]
    wide = json.loads((tmp_path / "wide" / "dataset.json").read_text())["camera"]
    assert CameraConfig.from_dict(std) == CameraConfig(image_size=32)
    assert CameraConfig.from_dict(wide) == CameraConfig(image_size=32, **WIDE)
    # the same drive (the camera changes no label), seen through another camera
    a, b = (sorted((tmp_path / name).glob("*/traj_data.pkl")) for name in ("std", "wide"))
    assert a[0].read_bytes() == b[0].read_bytes()
    fa, fb = (sorted((tmp_path / name).glob("*/0.jpg"))[0].read_bytes() for name in ("std", "wide"))
    assert fa != fb
    with pytest.raises(DatagenError, match="--camera-hfov"):
        DatagenConfig(out=str(tmp_path / "bad"), camera_hfov_deg=200.0, **kw).validate()


def test_cli_rejects_a_bad_camera_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pignav_demo.cli", "datagen", "--scene", "0", "--trajectories", "1",
                        "--out", str(tmp_path / "x"), "--camera-forward", "2"], capture_output=True, text=True)
    assert r.returncode == 2
    err = [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")]
    assert len(err) == 1 and "forward_m must be in [-0.5, 0.5]" in err[0] and not (tmp_path / "x").exists()


def test_eval_renders_the_given_camera_and_records_it():
    res = evaluate(OraclePolicy(), scene=0, levels=("easy",), episodes=1, image_size=32, progress=False,
                   camera=CameraConfig(image_size=32, **WIDE))  # fmt: skip
    assert res["config"]["camera"] == WIDE and res["levels"]["easy"]["sr"] == 1.0


def test_map_cache_is_per_camera(tmp_path):
    with World(0, image_size=32) as std, World(0, camera=CameraConfig(image_size=32, **WIDE)) as wide:
        a, b = map_cache_path(std, "f" * 64, tmp_path), map_cache_path(wide, "f" * 64, tmp_path)
        assert a != b and "_cam" in b.name and "_cam" not in a.name
        frames = [w.render() for w in (std, wide)]
    assert not np.array_equal(*frames)


@pytest.mark.parametrize("argv,has_image_size", [
    (["explore", "--scene", "0", "--tour-only"], True),
    (["record", "--model", "oracle", "--out", "{out}/replay.html"], False),
])
def test_explore_and_record_reject_a_bad_camera_in_one_line(tmp_path, argv, has_image_size):
    argv = [a.format(out=tmp_path) for a in argv]
    r = subprocess.run([sys.executable, "-m", "pignav_demo.cli", *argv, "--camera-hfov", "200"],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2, r.stderr
    err = [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")]
    assert len(err) == 1 and "hfov_deg" in err[0] and "--camera-hfov" in err[0], err
    assert ("--image-size" in err[0]) == has_image_size, err  # names only the command's own options
    assert list(tmp_path.iterdir()) == []


def test_diagnose_rejects_a_bad_camera_and_renders_the_recorded_one():
    from pignav_demo.diagnose import world_for

    r = subprocess.run([sys.executable, "-m", "pignav_demo.diagnose", "--camera-forward", "3", "--pairs", "0"],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and "forward_m must be in [-0.5, 0.5]" in r.stderr.splitlines()[-1], r.stderr
    with world_for(0, _Recorded(WIDE), 32) as wide, world_for(0, _Recorded(None), 32) as std:
        assert (wide.camera.hfov_deg, wide.camera.forward_m) == (120.0, 0.0)
        assert std.camera.mount() == CameraConfig().mount() and std.camera.image_size == 32
    with world_for(0, _Recorded(WIDE), 32, CameraConfig(image_size=32)) as given:  # an explicit camera wins
        assert given.camera.hfov_deg == 90.0


def test_pinned_contact_visibility_follows_the_camera_mount():
    from pignav_demo.diagnose import contact_visible

    bearings = np.arange(181)
    widest = {(fwd, half): int(bearings[contact_visible(np.radians(bearings), fwd, half)].max())
              for fwd, half in ((0.2, 45.0), (0.0, 60.0), (-0.35, 60.0))}
    # the standard camera sees contacts only near the heading; a rear-mounted wide one sees the whole side
    assert widest == {(0.2, 45.0): 22, (0.0, 60.0): 60, (-0.35, 60.0): 115}
