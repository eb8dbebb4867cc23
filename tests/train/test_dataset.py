import json
import math
import pickle

import cv2
import numpy as np
import pytest
import torch

from pignav_sdk import InvalidInputError
from pignav_sdk.preprocess import preprocess_images
from pignav_sdk.train.dataset import (
    NavDataset,
    Trajectory,
    augment_images,
    load_trajectories,
    read_traj_data,
    sample_targets,
    split_at_jumps,
)


def straight_then_left(spacing=0.5):
    """Drive +x for 4 steps, turn 90 deg left in place, drive +y for 3 steps (world frame)."""
    pos = [(i * spacing, 0.0) for i in range(5)] + [(4 * spacing, 0.0)]
    pos += [(4 * spacing, k * spacing) for k in (1, 2, 3)]
    yaw = [0.0] * 5 + [math.pi / 2] * 4
    return Trajectory("t", np.array(pos), np.array(yaw), [None] * 9, spacing)


def test_targets_hand_computed_straight_segment():
    traj = straight_then_left(spacing=0.5)
    tg = sample_targets(traj, t=0, g=3, num_waypoints=4)
    # waypoints: poses 1, 2, 3, then padded with the goal pose (index 3) -> x = 1, 2, 3, 3 spacings
    np.testing.assert_allclose(tg["waypoints"][:, 0], [1, 2, 3, 3], atol=1e-6)
    np.testing.assert_allclose(tg["waypoints"][:, 1], 0, atol=1e-6)
    np.testing.assert_allclose(tg["waypoints"][:, 2:], [[1, 0]] * 4, atol=1e-6)  # cos, sin of yaw 0
    np.testing.assert_allclose(tg["relative_pose"], [3, 0, 1, 0], atol=1e-6)
    assert tg["distance"] == pytest.approx(3.0)  # 3 steps of 0.5 m = 1.5 m = 3 spacings
    # global path: indices floor(k * 3 / 4) for k = 1..4 -> 0, 1, 2, 3
    np.testing.assert_allclose(tg["global_path"][:, 0], [0, 1, 2, 3], atol=1e-6)


def test_targets_in_robot_frame_after_turn():
    traj = straight_then_left(spacing=0.5)
    # observation at index 5: at (2, 0) m facing +y (yaw pi/2). Index 8 is at (2, 1.5) m: 1.5 m straight ahead.
    tg = sample_targets(traj, t=5, g=8, num_waypoints=10)
    np.testing.assert_allclose(tg["relative_pose"], [3, 0, 1, 0], atol=1e-6)
    # waypoints past the goal (and the end of the trajectory) repeat the goal pose
    np.testing.assert_allclose(tg["waypoints"][:3, 0], [1, 2, 3], atol=1e-6)
    np.testing.assert_allclose(tg["waypoints"][3:], np.tile([3, 0, 1, 0], (7, 1)), atol=1e-6)
    # global path with g - t = 3 < N: floor(k*3/10) = 0,0,0,1,1,1,2,2,2,3
    np.testing.assert_allclose(tg["global_path"][:, 0], [0, 0, 0, 1, 1, 1, 2, 2, 2, 3], atol=1e-6)
    assert tg["distance"] == pytest.approx(3.0)


def test_targets_across_the_turn_and_goal_equals_obs():
    traj = straight_then_left(spacing=0.5)
    tg = sample_targets(traj, t=3, g=6, num_waypoints=3)
    # from (1.5, 0) facing +x: index 4 at 1 spacing ahead; index 5 same place turned left; index 6 one left
    np.testing.assert_allclose(tg["waypoints"], [[1, 0, 1, 0], [1, 0, 0, 1], [1, 1, 0, 1]], atol=1e-6)
    assert tg["distance"] == pytest.approx(2.0)  # the in-place turn adds no path length
    same = sample_targets(traj, t=2, g=2, num_waypoints=3)
    np.testing.assert_allclose(same["waypoints"], np.tile([0, 0, 1, 0], (3, 1)), atol=1e-6)
    assert same["distance"] == 0
    with pytest.raises(IndexError):
        sample_targets(traj, t=4, g=2)


def test_split_at_jumps():
    pos = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [40, 0], [41, 0], [42, 0]], float)
    assert split_at_jumps(pos) == [(0, 4), (4, 7)]
    assert split_at_jumps(pos[:4]) == [(0, 4)]
    # a robot that stood still for 50 frames, then drove: nothing is a jump (the mean is over moving steps) ...
    idle = np.concatenate([np.zeros((50, 2)), np.stack([np.arange(1, 11) * 0.25, np.zeros(10)], 1)])
    assert split_at_jumps(idle) == [(0, 60)]
    # ... and a real jump after standing still is still cut
    jumped = np.concatenate([idle, idle[-1] + [[5.0, 0], [5.25, 0], [5.5, 0]]])
    assert split_at_jumps(jumped) == [(0, 60), (60, 63)]
    # odometry that jitters by a few millimetres while standing: a tenth of the spacing is "standing" too
    rng = np.random.default_rng(0)
    jitter = np.concatenate([rng.uniform(-0.002, 0.002, (100, 2)), idle[50:]])
    assert split_at_jumps(jitter, min_step=0.025) == [(0, 110)]


def test_read_traj_data_refuses_code(tmp_path):
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    bad = tmp_path / "traj_data.pkl"
    bad.write_bytes(pickle.dumps({"position": Evil(), "yaw": np.zeros(3)}))
    with pytest.raises(InvalidInputError, match="refusing"):
        read_traj_data(bad)
    assert not marker.exists()
    good = tmp_path / "good.pkl"
    good.write_bytes(pickle.dumps({"position": np.ones((3, 2)), "yaw": np.zeros(3)}))
    pos, yaw = read_traj_data(good)
    assert pos.shape == (3, 2) and yaw.shape == (3,)


def test_load_and_batch(gnm_dataset):
    trajs = load_trajectories(gnm_dataset)
    assert len(trajs) == 6 and all(t.spacing == 0.25 for t in trajs)
    ds = NavDataset([gnm_dataset], image_size=32, split="all", progress=False)
    assert len(ds) == 6 * 30
    assert ds.frames.shape == (180, 32, 32, 3) and ds.frames.dtype == np.uint8
    b = ds.batch(np.arange(8), np.random.default_rng(0), augment=True)
    assert b.obs.shape == (8, 3, 32, 32) and b.goal.shape == (8, 3, 32, 32)
    assert b.targets["waypoints"].shape == (8, 10, 4) and b.targets["distance"].shape == (8,)
    # same rng -> same batch (goal choice and augmentation are a function of the rng)
    b2 = ds.batch(np.arange(8), np.random.default_rng(0), augment=True)
    assert (b.obs == b2.obs).all() and (b.targets["distance"] == b2.targets["distance"]).all()
    # the cache is reused: a second dataset reads the same memory-mapped frames
    ds2 = NavDataset([gnm_dataset], image_size=32, split="all", progress=False)
    assert isinstance(ds2.frames, np.memmap) and np.array_equal(ds.frames, ds2.frames)


def test_frames_rendered_again_into_the_same_folder_are_decoded_again(gnm_dataset):
    import os

    ds = NavDataset([gnm_dataset], image_size=32, split="all", progress=False)
    first = sorted(p for p in gnm_dataset.iterdir() if p.is_dir() and not p.name.startswith("."))[0]
    white = np.full((64, 64, 3), 255, np.uint8)
    cv2.imwrite(str(first / "0.jpg"), white)
    st = (first / "0.jpg").stat()
    os.utime(first / "0.jpg", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # a later render, whatever the clock
    again = NavDataset([gnm_dataset], image_size=32, split="all", progress=False)
    i = next(k for k, f in enumerate(f for t in again.trajectories for f in t.frames) if f == first / "0.jpg")
    assert again.frames[i].min() > 240 and not np.array_equal(ds.frames[i], again.frames[i])


def test_splits_are_disjoint(gnm_dataset):
    train = NavDataset([gnm_dataset], image_size=32, split="train", val_fraction=0.5, progress=False)
    val = NavDataset([gnm_dataset], image_size=32, split="val", val_fraction=0.5, progress=False)
    names_t = {t.name for t in train.trajectories}
    names_v = {t.name for t in val.trajectories}
    assert names_t and names_v and not names_t & names_v
    assert len(names_t | names_v) == 6


def test_spacing_required(tmp_path, gnm_dataset):
    (gnm_dataset / "dataset.json").unlink()
    with pytest.raises(InvalidInputError, match="metric_waypoint_spacing"):
        load_trajectories(gnm_dataset)
    assert load_trajectories(gnm_dataset, spacing=0.3)[0].spacing == 0.3
    ds = NavDataset([f"{gnm_dataset}:0.3"], image_size=32, split="all", progress=False)
    assert ds.trajectories[0].spacing == 0.3


def test_augment_keeps_shape_and_changes_pixels():
    imgs = np.random.default_rng(0).integers(0, 255, (4, 32, 32, 3), dtype=np.uint8)
    out = augment_images(imgs, np.random.default_rng(1))
    assert out.shape == imgs.shape and out.dtype == np.uint8
    assert not np.array_equal(out, imgs)


def test_max_crop_zero_keeps_geometry():
    imgs = np.zeros((6, 32, 32, 3), np.uint8)
    imgs[:, :, 2] = 200  # a bright column at the left edge (a door frame beside the robot)
    kept = augment_images(imgs, np.random.default_rng(1), max_crop=0.0)
    # geometry unchanged: the column's pixels stay the brightest, in place, in every image
    assert (kept[:, :, 2].astype(int).sum(-1).min(-1) > kept[:, :, 3:].astype(int).sum(-1).max((-1, -2))).all()
    cropped = augment_images(imgs, np.random.default_rng(1), max_crop=0.3)
    assert not np.array_equal(cropped.argmax(2), kept.argmax(2))  # crops move (or cut off) the column
    assert not np.array_equal(kept, imgs)  # colour jitter is still applied
    with pytest.raises(InvalidInputError, match="max_crop"):
        augment_images(imgs, np.random.default_rng(1), max_crop=0.5)


def test_mirrored_samples():
    from pignav_sdk.train.dataset import mirror_targets

    traj = straight_then_left(spacing=0.5)
    tg = sample_targets(traj, t=3, g=6, num_waypoints=3)
    m = mirror_targets(tg)
    # the left turn becomes a right turn: y and sin(yaw) flip, x and cos(yaw) stay, distance stays
    np.testing.assert_allclose(m["waypoints"], [[1, 0, 1, 0], [1, 0, 0, -1], [1, -1, 0, -1]], atol=1e-6)
    assert m["distance"] == tg["distance"]
    np.testing.assert_allclose(mirror_targets(m)["global_path"], tg["global_path"])


def test_batch_flip_mirrors_images_and_labels(gnm_dataset):
    ds = NavDataset([gnm_dataset], image_size=32, split="all", progress=False)
    idx = np.arange(6)
    plain = ds.batch(idx, np.random.default_rng(3))
    flipped = ds.batch(idx, np.random.default_rng(3), flip_prob=1.0)
    # same goals (the rng draws goals first), every sample mirrored
    np.testing.assert_allclose(flipped.targets["waypoints"][..., 1], -plain.targets["waypoints"][..., 1])
    np.testing.assert_allclose(flipped.targets["distance"], plain.targets["distance"])
    assert torch.equal(flipped.obs, plain.obs.flip(-1))


def _share_frames(root, scenes):
    """Declare the trajectories of `root` to share the world frame of their scene (as the simulator's do)."""
    meta = json.loads((root / "dataset.json").read_text())
    names = sorted(p.parent.name for p in root.glob("*/traj_data.pkl"))
    meta.update(frame="world: x east, y north", trajectories=[{"name": n, "scene": scenes[i]}
                                                               for i, n in enumerate(names)])
    (root / "dataset.json").write_text(json.dumps(meta))


def test_negatives_come_from_the_same_building_and_far_enough(gnm_dataset):
    _share_frames(gnm_dataset, scenes=[0, 0, 0, 1, 1, 1])
    ds = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, negative_prob=1.0,
                    negative_min_distance=2.0, max_goal_frames=8)
    assert set(ds.group_frames) == {"world:0", "world:1"}
    rng = np.random.default_rng(0)
    found = 0
    for i in range(0, len(ds), 7):
        traj_id, t = (int(v) for v in ds.index[i])
        frame = ds.offsets[traj_id] + t
        pick = ds._pick_negative(traj_id, frame, rng)
        if pick is None:
            continue
        j, d = pick
        found += 1
        same_scene = ds.groups[traj_id]
        owner = int(np.searchsorted(ds.offsets, j, side="right") - 1)
        assert ds.groups[owner] == same_scene  # a look-alike of the same building, never another scene
        assert d == pytest.approx(float(np.linalg.norm(ds.positions[j] - ds.positions[frame]))) and d >= 2.0
    assert found > 10
    b = ds.batch(np.arange(0, len(ds), 3), np.random.default_rng(1))
    neg = b.targets["negative"] == 1
    assert neg.any()
    assert (b.targets["distance"][neg] * 0.25 >= 2.0 - 1e-5).all()  # a lower bound in spacings, >= 2 m
    assert (b.targets["distance"][neg] <= 8 + 1e-5).all()  # capped at max_goal_frames
    capped = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, negative_prob=1.0,
                        negative_min_distance=2.0, max_goal_frames=8, negative_max_distance=2.0)
    c = capped.batch(np.arange(0, len(ds), 3), np.random.default_rng(1))
    cneg = c.targets["negative"] == 1
    assert cneg.any() and np.allclose(c.targets["distance"][cneg], 2.0 / 0.25)  # every bound >= 2 m, capped at 2 m
    assert (b.targets["waypoints"][neg] == 0).all() and (b.targets["relative_pose"][neg] == 0).all()


def test_negatives_need_a_shared_frame(gnm_dataset):
    plain = NavDataset([gnm_dataset], image_size=32, split="all", progress=False)
    assert (plain.batch(np.arange(8), np.random.default_rng(0)).targets["negative"] == 0).all()
    with pytest.raises(InvalidInputError, match="share a metric frame"):
        NavDataset([gnm_dataset], image_size=32, split="all", progress=False, negative_prob=0.5)
    with pytest.raises(InvalidInputError, match="negative_prob"):
        NavDataset([gnm_dataset], image_size=32, split="all", progress=False, negative_prob=1.5)


def test_backward_samples_swap_the_images_and_keep_the_path_distance(gnm_dataset):
    ds = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, backward_prob=1.0, max_goal_frames=8)
    idx = np.arange(0, len(ds), 5)
    # the same goals as the batch draws: pick_goal first, then (g > t) the swap's one uniform draw
    rng = np.random.default_rng(4)
    picks = []
    for i in idx:
        picks.append(ds.pick_goal(int(i), rng))
        if picks[-1][2] > picks[-1][1]:
            rng.uniform()
    b = ds.batch(idx, np.random.default_rng(4))
    back = b.targets["backward"].numpy() == 1
    assert back.any() and (~back).any()  # g == t samples stay forward (nothing to swap)
    for k, (traj_id, t, g) in enumerate(picks):
        off = ds.offsets[traj_id]
        o, gl = (g, t) if g > t else (t, g)
        assert back[k] == (g > t)
        ref_obs, _ = preprocess_images(ds.frames[off + o][None], 32, ds.preprocess)
        ref_goal, _ = preprocess_images(ds.frames[off + gl][None], 32, ds.preprocess)
        torch.testing.assert_close(b.obs[k], ref_obs[0])
        torch.testing.assert_close(b.goal[k], ref_goal[0])
        path = np.linalg.norm(np.diff(ds.trajectories[traj_id].positions[t : g + 1], axis=0), axis=1).sum()
        assert float(b.targets["distance"][k]) * 0.25 == pytest.approx(path, abs=1e-5)
    assert (b.targets["waypoints"][back] == 0).all() and (b.targets["negative"] == 0).all()
    plain = NavDataset([gnm_dataset], image_size=32, split="all", progress=False)
    assert "backward" not in plain.batch(idx, np.random.default_rng(4)).targets  # off: batches as before
    with pytest.raises(InvalidInputError, match="backward_prob"):
        NavDataset([gnm_dataset], image_size=32, split="all", progress=False, backward_prob=2.0)


def _write_pairs(root, rows):
    """A pairs.json for `root`: rows (name_a, i, name_b, j, metres)."""
    names = sorted({n for r in rows for n in (r[0], r[2])})
    pairs = [[names.index(a), i, names.index(b), j, d] for a, i, b, j, d in rows]
    (root / "pairs.json").write_text(json.dumps({"trajectories": names, "pairs": pairs}))


def test_cross_samples_take_another_drives_frame_and_its_path_length(gnm_dataset):
    pos = {n: read_traj_data(gnm_dataset / n / "traj_data.pkl")[0] for n in ("traj_000", "traj_001")}
    rows = [("traj_000", i, "traj_001", 29 - i, float(np.linalg.norm(pos["traj_000"][i] - pos["traj_001"][29 - i]))
             + 0.5) for i in range(0, 30, 3)]  # fmt: skip
    _write_pairs(gnm_dataset, rows)
    ds = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, cross_prob=1.0, max_goal_frames=8)
    names = [t.name.split("#")[0] for t in ds.trajectories]
    sample = {(names[int(tr)], int(t)): k for k, (tr, t) in enumerate(ds.index)}
    for (*_, d), (obs, goal) in [(r, e) for r in rows for e in ((r[:2], r[2:4]), (r[2:4], r[:2]))]:
        k = sample[obs]  # read both ways: either frame is the observation
        batch = ds.batch(np.array([k]), np.random.default_rng(0))
        assert float(batch.targets["cross"][0]) == 1 and float(batch.targets["negative"][0]) == 0
        assert float(batch.targets["distance"][0]) * 0.25 == pytest.approx(d, abs=1e-5)
        ref, _ = preprocess_images(ds.frames[ds.offsets[names.index(goal[0])] + goal[1]][None], 32, ds.preprocess)
        torch.testing.assert_close(batch.goal[0], ref[0])
        assert (batch.targets["waypoints"][0] == 0).all() and (batch.targets["relative_pose"][0] == 0).all()
    alone = sample[("traj_002", 4)]  # a frame without partners stays a plain sample
    b = ds.batch(np.array([alone]), np.random.default_rng(0))
    assert float(b.targets["cross"][0]) == 0 and float(b.targets["distance"][0]) > 0
    half = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, cross_prob=0.5, backward_prob=0.5)
    mixed = half.batch(np.array([sample[r[:2]] for r in rows] * 8), np.random.default_rng(1), flip_prob=1.0)
    cross, back = mixed.targets["cross"] == 1, mixed.targets["backward"] == 1
    assert cross.any() and (~cross).any() and not (cross & back).any()  # mirrored too: flags stay as they are
    plain = NavDataset([gnm_dataset], image_size=32, split="all", progress=False)
    assert "cross" not in plain.batch(np.arange(4), np.random.default_rng(0)).targets  # off: batches as before


def test_cross_samples_refuse_a_missing_or_foreign_pairs_file(gnm_dataset):
    opts = dict(image_size=32, split="all", progress=False, cross_prob=0.5)
    with pytest.raises(InvalidInputError, match="pignav-demo pairs"):
        NavDataset([gnm_dataset], **opts)
    with pytest.raises(InvalidInputError, match="cross_prob must be in"):
        NavDataset([gnm_dataset], image_size=32, split="all", progress=False, cross_prob=1.5)
    (gnm_dataset / "pairs.json").write_text(json.dumps({"pairs": [[0, 1, 1, 2, 1.0]]}))
    with pytest.raises(InvalidInputError, match="not a pairs file"):
        NavDataset([gnm_dataset], **opts)
    _write_pairs(gnm_dataset, [("traj_000", 0, "traj_001", 0, -1.0)])
    with pytest.raises(InvalidInputError, match="finite number of metres"):
        NavDataset([gnm_dataset], **opts)
    _write_pairs(gnm_dataset, [("traj_000", 0, "elsewhere_7", 0, 1.0)])
    with pytest.raises(InvalidInputError, match="elsewhere_7"):
        NavDataset([gnm_dataset], **opts)
    pos = [read_traj_data(gnm_dataset / n / "traj_data.pkl")[0][0] for n in ("traj_000", "traj_001")]
    straight = float(np.linalg.norm(pos[0] - pos[1]))
    _write_pairs(gnm_dataset, [("traj_000", 0, "traj_001", 0, straight - 0.5)])  # shorter than the straight line
    with pytest.raises(InvalidInputError, match="does not belong to these trajectories"):
        NavDataset([gnm_dataset], **opts)
    _write_pairs(gnm_dataset, [("traj_000", 0, "traj_001", 0, straight)])
    assert len(NavDataset([gnm_dataset], **opts).cross_goal) == 2  # one pair, both ways
