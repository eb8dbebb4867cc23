"""Dataset generation: GNM layout, round trip through a reader, determinism, errors."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pignav_demo.datagen import DatagenConfig, DatagenError, generate_dataset, read_gnm_trajectory

from pignav_sdk.checkpoint import code_version


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "a"
    cfg = DatagenConfig(scenes=[0], trajectories=3, out=str(out), image_size=48, seed=5, max_length_m=6.0)
    meta = generate_dataset(cfg, progress=False)
    return out, meta


def test_gnm_layout_round_trip(dataset):
    out, meta = dataset
    side = json.loads((out / "dataset.json").read_text())
    assert side["metric_waypoint_spacing"] == 0.25 and side["scenes"] == [0] and side["image_size"] == 48
    assert side["camera"]["hfov_deg"] == 90.0
    assert len(side["trajectories"]) == 3
    assert side["code"] == code_version()  # the code that wrote it (package version, git commit)
    for t in side["trajectories"]:
        pos, yaw, frames = read_gnm_trajectory(out / t["name"])
        assert pos.shape == (t["frames"], 2) and yaw.shape == (t["frames"],)
        assert len(frames) == t["frames"] and frames[0].shape == (48, 48, 3)
        steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
        assert np.all(steps <= 0.25 + 1e-6) and np.median(steps) == pytest.approx(0.25, abs=1e-6)
        raw = np.load(out / t["name"] / "frames.npy")
        assert raw.shape == (t["frames"], 48, 48, 3) and raw.dtype == np.uint8
        # the JPEG is the raw frame up to compression
        assert np.abs(raw[0].astype(int) - frames[0].astype(int)).mean() < 8


def test_sdk_reader_accepts_it(dataset):
    out, _ = dataset
    pytest.importorskip("pignav_sdk.train")
    from pignav_sdk.train import load_trajectories

    trajs = load_trajectories(out)
    assert len(trajs) >= 3


def test_deterministic_and_worker_independent(dataset, tmp_path):
    out, _ = dataset
    again = tmp_path / "b"
    generate_dataset(DatagenConfig(scenes=[0], trajectories=3, out=str(again), image_size=48, seed=5, workers=2,
                                   max_length_m=6.0),
                     progress=False)
    assert _files(out) == _files(again)


def test_many_scenes_same_with_workers(tmp_path):
    # two workers, each switching between the two scenes' worlds, give the dataset one process gives
    kw = dict(scenes=[3, 4], trajectories=2, image_size=32, seed=2, max_length_m=4.0)
    one, two = tmp_path / "one", tmp_path / "two"
    generate_dataset(DatagenConfig(out=str(one), workers=1, **kw), progress=False)
    generate_dataset(DatagenConfig(out=str(two), workers=2, **kw), progress=False)
    assert _files(one) == _files(two)
    assert {p.name[:5] for p in two.iterdir() if p.is_dir()} == {"s0003", "s0004"}


def test_refuses_non_empty_out(dataset):
    out, _ = dataset
    with pytest.raises(DatagenError, match="not empty"):
        generate_dataset(DatagenConfig(scenes=[0], trajectories=1, out=str(out)), progress=False)


def test_cli_error_is_one_line(dataset):
    out, _ = dataset
    r = subprocess.run([sys.executable, "-m", "pignav_demo.cli", "datagen", "--scene", "0", "--trajectories", "1",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2
    err = [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")]
    assert len(err) == 1 and "not empty" in err[0]


def test_branches_share_a_prefix_and_diverge(dataset, tmp_path):
    """--branches: the group's first trajectory is the unbranched one; each branch keeps frames of the shared
    route (same poses, same images) and then drives to a different goal."""
    base_out, _ = dataset
    out = tmp_path / "br"
    meta = generate_dataset(DatagenConfig(scenes=[0], trajectories=2, out=str(out), image_size=48, seed=5,
                                          max_length_m=6.0, branches=3, branch_prefix=4), progress=False)
    names = [t["name"] for t in meta["trajectories"]]
    assert names[0] == "s0000_t00000" and all(t["branch"] in (0, 1, 2) for t in meta["trajectories"])
    # branch 0 of group g is exactly task g of the unbranched dataset (same seed)
    unbranched = {t["index"]: t["name"] for t in json.loads((base_out / "dataset.json").read_text())["trajectories"]}
    pos_u, _, _ = read_gnm_trajectory(base_out / unbranched[1])
    group1 = [t for t in meta["trajectories"] if t["index"] == 1]
    base_pos, _, _ = read_gnm_trajectory(out / group1[0]["name"])
    np.testing.assert_array_equal(pos_u, base_pos)
    base_raw = np.load(out / group1[0]["name"] / "frames.npy")
    for t in group1[1:]:
        pos, _, _ = read_gnm_trajectory(out / t["name"])
        raw = np.load(out / t["name"] / "frames.npy")
        # the branch starts on the base route: its first pose is a base pose with the identical render
        k = int(np.argmin(np.linalg.norm(base_pos - pos[0], axis=1)))
        assert np.linalg.norm(base_pos[k] - pos[0]) < 1e-9
        np.testing.assert_array_equal(raw[0], base_raw[k])
        # ...and ends somewhere else: a different goal
        assert np.linalg.norm(pos[-1] - base_pos[-1]) > 1.0


def test_branch_options_are_validated(tmp_path):
    with pytest.raises(DatagenError, match="branches"):
        DatagenConfig(out=str(tmp_path / "x"), branches=0).validate()
    with pytest.raises(DatagenError, match="branch_prefix"):
        DatagenConfig(out=str(tmp_path / "x"), branch_prefix=-1).validate()


def test_clearance_expert_changes_the_drives_not_the_tasks(tmp_path):
    cfg = dict(scenes=[0], trajectories=3, image_size=32, max_length_m=10.0, seed=5, recovery_prob=0.0,
               heading_noise_deg=0.0)
    tight = generate_dataset(DatagenConfig(out=str(tmp_path / "t"), **cfg), progress=False)
    clear = generate_dataset(DatagenConfig(out=str(tmp_path / "c"), clearance_weight=3.0, **cfg), progress=False)
    assert clear["options"]["clearance_weight"] == 3.0 and tight["options"]["clearance_weight"] == 0.0
    from pignav_demo.scene import ROBOT_RADIUS, generate_scene

    grid = generate_scene(0).occupancy()
    differ, near = 0, {"t": 0.0, "c": 0.0}
    for r in tight["trajectories"]:
        pt, _, _ = read_gnm_trajectory(tmp_path / "t" / r["name"])
        pc, _, _ = read_gnm_trajectory(tmp_path / "c" / r["name"])
        np.testing.assert_allclose(pt[0], pc[0])  # same task: the same start...
        differ += int(len(pt) != len(pc) or not np.allclose(pt, pc))
        for key, pos in (("t", pt), ("c", pc)):
            near[key] += float(np.mean(grid.clearance_at(pos[:, 0], pos[:, 1]) < ROBOT_RADIUS + 0.15))
    assert differ >= 1  # ...driven along other paths
    assert near["c"] <= near["t"]


def test_clearance_options_are_validated(tmp_path):
    with pytest.raises(DatagenError, match="clearance_weight"):
        DatagenConfig(out=str(tmp_path / "x"), clearance_weight=-2).validate()
    with pytest.raises(DatagenError, match="preferred_clearance"):
        DatagenConfig(out=str(tmp_path / "x"), preferred_clearance=0).validate()


def test_contact_starts_touch_an_obstacle_and_leave_the_rest_unchanged(tmp_path):
    from pignav_demo.robot import World

    cfg = dict(scenes=[0], trajectories=6, image_size=32, max_length_m=8.0, seed=3, max_frames=6)
    plain = generate_dataset(DatagenConfig(out=str(tmp_path / "p"), **cfg), progress=False)
    half = generate_dataset(DatagenConfig(out=str(tmp_path / "h"), contact_prob=0.5, contact_gap=0.0, **cfg),
                            progress=False)
    assert half["options"]["contact_prob"] == 0.5 and "contact_start" not in plain["trajectories"][0]
    contact = [r for r in half["trajectories"] if r.get("contact_start")]
    assert 1 <= len(contact) < 6
    with World(0, image_size=32) as world:
        blocked = 0
        for r in half["trajectories"]:
            pos, yaw, _ = read_gnm_trajectory(tmp_path / "h" / r["name"])
            if not r.get("contact_start"):  # not drawn: byte for byte the trajectory without contact starts
                assert _files(tmp_path / "h" / r["name"]) == _files(tmp_path / "p" / r["name"])
                continue
            # touching: free where it stands, an obstacle within 2 cm (one 1 cm walk step and grid rounding)
            assert world.is_free(*pos[0])
            assert world.clearance(*pos[0]) <= world.robot_radius + 0.06
            world.set_pose((pos[0, 0], pos[0, 1], yaw[0]), check=False)
            blocked += int(world.move_relative(0.25, 0.0, 0.0).collided)
        assert blocked >= 1  # a move straight ahead runs into what it touches
    with pytest.raises(DatagenError, match="contact_prob"):
        DatagenConfig(out=str(tmp_path / "x"), contact_prob=1.5).validate()
    with pytest.raises(DatagenError, match="contact_gap"):
        DatagenConfig(out=str(tmp_path / "x"), contact_gap=-0.1).validate()


def test_contact_starts_figure(tmp_path):
    import cv2
    from pignav_demo.make_figures import contact_starts_figure

    contact_starts_figure(tmp_path / "c.png", n=12, views=2)
    img = cv2.imread(str(tmp_path / "c.png"))
    assert img is not None and img.shape[1] > img.shape[0] > 300


def test_recovery_angle_narrows_the_rotation_of_perturbed_starts(tmp_path):
    cfg = dict(scenes=[0], trajectories=5, image_size=32, max_length_m=6.0, seed=9, recovery_prob=1.0, max_frames=3)
    wide = generate_dataset(DatagenConfig(out=str(tmp_path / "w"), **cfg), progress=False)
    narrow = generate_dataset(DatagenConfig(out=str(tmp_path / "n"), recovery_angle_deg=(5.0, 20.0), **cfg),
                              progress=False)
    assert list(narrow["options"]["recovery_angle_deg"]) == [5.0, 20.0]
    assert wide["options"]["recovery_angle_deg"] is None
    for r in wide["trajectories"]:
        pw, yw, _ = read_gnm_trajectory(tmp_path / "w" / r["name"])
        pn, yn, _ = read_gnm_trajectory(tmp_path / "n" / r["name"])
        np.testing.assert_allclose(pw[0], pn[0])  # the same draws: the same start, only the rotation differs
        # yaw = heading +- a, a = lo + u (hi - lo) with the same u: the two differ by (0.6 - 5 deg) + u (1.0 - 15 deg)
        d = abs(math.remainder(float(yw[0] - yn[0]), 2 * math.pi))
        assert 0.6 - math.radians(5) - 1e-6 <= d <= 1.6 - math.radians(20) + 1e-6
    for bad in [(30.0, 10.0), (-5.0, 20.0), (5.0, 200.0), (5.0,)]:
        with pytest.raises(DatagenError, match="recovery_angle_deg"):
            DatagenConfig(out=str(tmp_path / "x"), recovery_angle_deg=bad).validate()


def _interrupted(monkeypatch, module, finish: int, half: str):
    """Make ``module._job`` run ``finish`` jobs, then leave the next job's trajectory ``half`` written and stop
    as a kill would (KeyboardInterrupt, not an exception the writer could handle)."""
    real, calls = module._job, []

    def job(args):
        if len(calls) == finish:
            d = Path(args[0]["out"]) / half
            d.mkdir()
            (d / "0.jpg").write_bytes(b"half")
            (d / "999.jpg").write_bytes(b"stray")  # a file the rerun does not overwrite: only a clean-up removes it
            raise KeyboardInterrupt
        calls.append(args)
        return real(args)

    monkeypatch.setattr(module, "_job", job)


def test_resume_finishes_an_interrupted_run(dataset, tmp_path, monkeypatch, capsys):
    import pignav_demo.datagen as datagen

    full, _ = dataset
    out = tmp_path / "cut"
    cfg = DatagenConfig(scenes=[0], trajectories=3, out=str(out), image_size=48, seed=5, max_length_m=6.0)
    _interrupted(monkeypatch, datagen, 2, "s0000_t00002")
    with pytest.raises(KeyboardInterrupt):
        generate_dataset(cfg, progress=False)
    monkeypatch.undo()
    assert not (out / "dataset.json").exists() and (out / ".progress").is_dir()
    with pytest.raises(DatagenError, match="--resume to finish"):
        generate_dataset(cfg, progress=False)
    with pytest.raises(DatagenError, match=r"other options \(seed: 5 there, 6 now\)"):
        generate_dataset(DatagenConfig(**{**cfg.__dict__, "seed": 6}), progress=False, resume=True)
    capsys.readouterr()
    meta = generate_dataset(cfg, progress=False, resume=True)
    assert "2 jobs finished before, 1 half-written trajectories removed" in capsys.readouterr().err
    assert len(meta["trajectories"]) == 3
    assert _files(out) == _files(full)  # byte for byte what the uninterrupted run wrote, journal gone
    again = generate_dataset(cfg, progress=False, resume=True)  # finished: left as it is
    assert again == meta and "is complete" in capsys.readouterr().err and _files(out) == _files(full)
    with pytest.raises(DatagenError, match="other options"):
        generate_dataset(DatagenConfig(**{**cfg.__dict__, "trajectories": 4}), progress=False, resume=True)


def test_resume_refuses_a_folder_it_did_not_write(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(DatagenError, match="no interrupted run to resume"):
        generate_dataset(DatagenConfig(scenes=[0], trajectories=1, out=str(out), image_size=32), progress=False,
                         resume=True)
    assert (out / "notes.txt").read_text() == "keep me" and sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    fresh = generate_dataset(DatagenConfig(scenes=[0], trajectories=1, out=str(tmp_path / "new"), image_size=32,
                                           max_length_m=4.0), progress=False, resume=True)  # nothing to resume: runs
    assert len(fresh["trajectories"]) == 1


def test_cli_resume_of_a_finished_dataset_changes_nothing(dataset):
    out, _ = dataset
    before = _files(out)
    r = subprocess.run([sys.executable, "-m", "pignav_demo.cli", "datagen", "--scene", "0", "--trajectories", "3",
                        "--out", str(out), "--image-size", "48", "--seed", "5", "--max-length", "6", "--resume"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "is complete" in r.stderr and "wrote 3 trajectories" in r.stdout and _files(out) == before
