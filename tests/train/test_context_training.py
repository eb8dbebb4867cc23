"""Training with context frames: samples hold frames t-1 .. t-K, augmented with their observation, and a
checkpoint without context can be given some."""

import numpy as np
import pytest
import torch

from pignav_sdk import ConfigError, InvalidInputError, PigNavConfig, Policy
from pignav_sdk.preprocess import preprocess_images
from pignav_sdk.train import TrainConfig, Trainer
from pignav_sdk.train.dataset import NavDataset, augment_images

TINY = PigNavConfig(size="custom", width=32, depth=2, num_heads=2, image_size=32, patch_size=8, head_hidden=32)


def black_frame(ds: NavDataset) -> torch.Tensor:
    """A black frame as preprocessing leaves it: the context of a frame before the trajectory's start."""
    return preprocess_images(np.zeros((1, 32, 32, 3), np.uint8), 32, ds.preprocess)[0][0]


def test_context_frames_are_the_previous_ones_black_before_the_start(gnm_dataset):
    ds = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, context_frames=2)
    plain = NavDataset([gnm_dataset], image_size=32, split="all", progress=False)
    # samples 0, 1, 5 of the first trajectory: t = 0, 1, 5 -> context (-, -), (0, -), (4, 3); "-": black
    b = ds.batch(np.array([0, 1, 5]), np.random.default_rng(0))
    ref = plain.batch(np.array([0, 1, 5]), np.random.default_rng(0))
    assert torch.equal(b.obs, ref.obs) and torch.equal(b.goal, ref.goal)  # context adds, changes nothing else
    assert plain.batch(np.array([0]), np.random.default_rng(0)).context is None
    frames = plain.batch(np.arange(6), np.random.default_rng(0)).obs  # frames 0..5 as observations
    frames = torch.cat([frames, black_frame(ds)[None]])  # index -1: black
    assert b.context.shape == (3, 2, 3, 32, 32)
    for row, (k1, k2) in enumerate([(-1, -1), (0, -1), (4, 3)]):
        assert torch.equal(b.context[row, 0], frames[k1]) and torch.equal(b.context[row, 1], frames[k2])
    assert torch.allclose(black_frame(ds), Policy.from_config(TINY)._missing_frame(b.obs[:1]))  # as inference pads


def test_augmentation_and_flips_treat_a_sample_alike(gnm_dataset):
    ds = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, context_frames=2)
    b = ds.batch(np.array([0, 30, 60]), np.random.default_rng(3), augment=True, flip_prob=1.0)
    # t = 0: no history yet, so its context stays black whatever the crop, jitter and flip
    assert torch.equal(b.context, black_frame(ds).expand(3, 2, 3, 32, 32))
    b1 = ds.batch(np.array([1]), np.random.default_rng(4), augment=True, flip_prob=1.0)  # t = 1: one real frame
    assert torch.equal(b1.context[0, 1], black_frame(ds)) and not torch.equal(b1.context[0, 0], black_frame(ds))
    # one crop and one jitter for a whole (1 + K)-frame stack: equal frames stay equal, different ones differ
    rng = np.random.default_rng(0)
    img, other = rng.integers(0, 255, (2, 2, 32, 32, 3), dtype=np.uint8)
    stack = augment_images(np.stack([img, img, other], 1), np.random.default_rng(1))
    assert np.array_equal(stack[:, 0], stack[:, 1]) and not np.array_equal(stack[:, 0], stack[:, 2])
    assert not np.array_equal(stack[:, 0], img)  # it did augment


def test_finetune_adds_context_to_a_checkpoint(gnm_dataset, tmp_path):
    base = Policy.from_config(TINY, seed=3)
    base.save_pretrained(tmp_path / "base")
    kw = dict(data=[str(gnm_dataset)], epochs=1, steps_per_epoch=2, batch_size=8, warmup_steps=1,
              val_fraction=0.0, bf16="off", save_every=1000, init=str(tmp_path / "base"), context_frames=2)
    tr = Trainer(TrainConfig(out=str(tmp_path / "run"), **kw), progress=False)
    assert tr.model.config.context_frames == 2 and tr.provenance["context_frames_added"] == 2
    assert not tr.model.context_embed.proj.weight.any() and not tr.model.motion_embed[2].weight.any()
    batch = tr.train_set.batch(np.arange(8, 16), np.random.default_rng(0))
    with torch.no_grad():  # before training: exactly the checkpoint
        assert torch.equal(tr.model(batch.obs, batch.goal, batch.context)["waypoints"],
                           base.model(batch.obs, batch.goal)["waypoints"])
    out = tr.run()
    trained = Policy.from_pretrained(out)
    assert trained.context_frames == 2 and trained.model.context_embed.proj.weight.abs().sum() > 0
    # resuming keeps the model's own context (a second run of 2 more steps continues from step 2); the same
    # command plus resume works, another K is refused
    tr2 = Trainer(TrainConfig(out=str(tmp_path / "run"), **{**kw, "epochs": 2}), progress=False)
    assert tr2.resuming and tr2.global_step == 2 and tr2.model.config.context_frames == 2
    with pytest.raises(ConfigError, match="a resumed run keeps them"):
        Trainer(TrainConfig(out=str(tmp_path / "run"), **{**kw, "context_frames": 3}), progress=False)
    with pytest.raises(ConfigError, match="already takes 2 context frames"):
        Trainer(TrainConfig(out=str(tmp_path / "run3"), **{**kw, "init": str(out), "context_frames": 1}),
                progress=False)


def test_sample_frames_rows_limit_the_observations(gnm_dataset, tmp_path):
    """A folder of symlinks whose rows say "sample_frames": 1 (after "context_prefix": 2) samples only frame 2 of
    each trajectory, with frames 0-1 as its context and the later frames still its targets."""
    import json

    names = sorted(p.name for p in gnm_dataset.iterdir() if p.is_dir() and not p.name.startswith("."))
    view = tmp_path / "view"
    view.mkdir()
    for n in names:
        (view / n).symlink_to(gnm_dataset / n)
    rows = [{"name": n, "context_prefix": 2, "sample_frames": 1} for n in names]
    (view / "dataset.json").write_text(json.dumps({"metric_waypoint_spacing": 0.25, "trajectories": rows}))
    ds = NavDataset([view], image_size=32, split="all", progress=False, context_frames=2)
    full = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, context_frames=2)
    assert len(ds) == len(names) and (ds.index[:, 1] == 2).all()
    b, ref = ds.batch(np.array([0]), np.random.default_rng(0)), full.batch(np.array([2]), np.random.default_rng(0))
    assert torch.equal(b.obs, ref.obs) and torch.equal(b.context, ref.context)
    assert torch.equal(b.targets["waypoints"], ref.targets["waypoints"])  # same goal draw, same targets
    rows[0]["sample_frames"] = 0
    (view / "dataset.json").write_text(json.dumps({"metric_waypoint_spacing": 0.25, "trajectories": rows}))
    with pytest.raises(Exception, match="sample_frames 0"):
        NavDataset([view], image_size=32, split="all", progress=False, cache=False)



def test_goal_end_rows_pair_every_observation_with_the_last_frame(gnm_dataset, tmp_path):
    """"goal": "end" (with "sample_frames": 3): the first three frames of each trajectory, each against its last
    frame, whatever max_goal_frames says; the targets are the paper's for that pair."""
    import json

    from pignav_sdk.train.dataset import sample_targets

    names = sorted(p.name for p in gnm_dataset.iterdir() if p.is_dir() and not p.name.startswith("."))
    view = tmp_path / "far"
    view.mkdir()
    for n in names:
        (view / n).symlink_to(gnm_dataset / n)
    rows = [{"name": n, "sample_frames": 3, "goal": "end"} for n in names]
    (view / "dataset.json").write_text(json.dumps({"metric_waypoint_spacing": 0.25, "trajectories": rows}))
    ds = NavDataset([view], image_size=32, split="all", progress=False, max_goal_frames=2)
    full = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, max_goal_frames=2)
    assert len(ds) == 3 * len(names)
    rng = np.random.default_rng(0)
    for i in range(len(ds)):
        traj_id, t, g = ds.pick_goal(i, rng)
        assert t < 3 and g == len(ds.trajectories[traj_id]) - 1
    last = [full.offsets[k] + len(tr) - 1 for k, tr in enumerate(full.trajectories)]
    b = ds.batch(np.arange(len(ds)), np.random.default_rng(1))
    whole = full.batch(np.array([full.offsets[k] for k in range(len(names))]), np.random.default_rng(1))
    for i, (traj_id, t) in enumerate(ds.index):
        traj = ds.trajectories[traj_id]
        want = sample_targets(traj, int(t), len(traj) - 1)
        np.testing.assert_allclose(b.targets["relative_pose"][i].numpy(), want["relative_pose"], atol=1e-6)
        assert torch.equal(b.goal[i], preprocess_images(full.frames[last[traj_id]][None], 32, full.preprocess)[0][0])
    # the plain folder's goals stay within max_goal_frames: none of its first frames sees its last one
    assert not any(torch.equal(whole.goal[k], b.goal[3 * k]) for k in range(len(names)))
    # a jump splits a trajectory: the goal is its segment's last frame (frame 9 before a jump at 10)
    import pickle

    from pignav_sdk.train.dataset import read_traj_data

    pos, yaw = read_traj_data(gnm_dataset / names[0] / "traj_data.pkl")
    pos[10:] += 20.0
    with open(gnm_dataset / names[0] / "traj_data.pkl", "wb") as f:
        pickle.dump({"position": pos, "yaw": yaw}, f)
    split = NavDataset([view], image_size=32, split="all", progress=False, cache=False)
    assert len(split) == 3 * len(names) and len(split.trajectories[0]) == 10
    assert {split.pick_goal(i, rng)[2] for i in range(3)} == {9}
    rows[0]["goal"] = "start"
    (view / "dataset.json").write_text(json.dumps({"metric_waypoint_spacing": 0.25, "trajectories": rows}))
    with pytest.raises(InvalidInputError, match="goal 'start'; expected 'end'"):
        NavDataset([view], image_size=32, split="all", progress=False, cache=False)


def test_blocked_tries_rows_show_the_observation_as_its_newest_context(gnm_dataset, tmp_path):
    """"blocked_tries": n in a row: the newest n context frames of its samples are the observation (the robot
    tried to move n more times and did not), then the recorded frames."""
    import json

    names = sorted(p.name for p in gnm_dataset.iterdir() if p.is_dir() and not p.name.startswith("."))
    full = NavDataset([gnm_dataset], image_size=32, split="all", progress=False, context_frames=2)
    ref = full.batch(np.array([2]), np.random.default_rng(0))  # frame 2 of the first trajectory: context (1, 0)
    for tries in (1, 2, 5):
        view = tmp_path / f"blocked{tries}"
        view.mkdir()
        for n in names:
            (view / n).symlink_to(gnm_dataset / n)
        rows = [{"name": n, "context_prefix": 2, "sample_frames": 1, "blocked_tries": tries} for n in names]
        (view / "dataset.json").write_text(json.dumps({"metric_waypoint_spacing": 0.25, "trajectories": rows}))
        ds = NavDataset([view], image_size=32, split="all", progress=False, context_frames=2)
        b = ds.batch(np.array([0]), np.random.default_rng(0))
        assert torch.equal(b.obs, ref.obs) and torch.equal(b.targets["waypoints"], ref.targets["waypoints"])
        assert torch.equal(b.context[0, 0], b.obs[0])  # the newest: the observation itself
        assert torch.equal(b.context[0, 1], b.obs[0] if tries >= 2 else ref.context[0, 0])
        aug = ds.batch(np.array([0, 1]), np.random.default_rng(0), augment=True)
        assert torch.equal(aug.context[:, 0], aug.obs)  # augmented alike
    rows[0]["blocked_tries"] = -1
    (view / "dataset.json").write_text(json.dumps({"metric_waypoint_spacing": 0.25, "trajectories": rows}))
    with pytest.raises(Exception, match="blocked_tries -1"):
        NavDataset([view], image_size=32, split="all", progress=False, cache=False)
