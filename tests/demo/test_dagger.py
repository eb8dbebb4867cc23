import json

import numpy as np
import pytest
from pignav_demo.dagger import DaggerConfig, generate_onpolicy
from pignav_demo.datagen import DatagenError

from pignav_sdk.train import load_trajectories


def test_onpolicy_rollouts_are_expert_labelled_and_deterministic(tmp_path):
    cfg = dict(model="random", scenes=[0], rollouts=2, handovers=2, max_steps=6, image_size=32)
    a = generate_onpolicy(DaggerConfig(out=str(tmp_path / "a"), **cfg), progress=False)
    b = generate_onpolicy(DaggerConfig(out=str(tmp_path / "b"), **cfg), progress=False)
    assert a["trajectories"] == b["trajectories"] and a["num_frames"] > 0
    trajs = load_trajectories(tmp_path / "a")
    assert {t.name.split("#")[0] for t in trajs} == {r["name"] for r in a["trajectories"]}
    for t in trajs:  # expert drives: frames about one spacing apart, never a jump
        steps = np.linalg.norm(np.diff(t.positions, axis=0), axis=1)
        assert steps.max() <= 0.25 + 1e-6
    meta = json.loads((tmp_path / "a" / "dataset.json").read_text())
    assert meta["metric_waypoint_spacing"] == 0.25 and meta["model"] == "random"


def test_onpolicy_refuses_bad_input(tmp_path):
    with pytest.raises(DatagenError):
        generate_onpolicy(DaggerConfig(model="random", rollouts=0, out=str(tmp_path / "x")), progress=False)
    with pytest.raises(Exception, match="available"):
        generate_onpolicy(DaggerConfig(model="no-such-model", out=str(tmp_path / "y")), progress=False)


def test_onpolicy_max_frames_caps_each_expert_drive(tmp_path):
    cfg = dict(model="random", scenes=[0], rollouts=3, handovers=2, max_steps=6, image_size=32)
    full = generate_onpolicy(DaggerConfig(out=str(tmp_path / "full"), **cfg), progress=False)
    short = generate_onpolicy(DaggerConfig(out=str(tmp_path / "short"), max_frames=4, **cfg), progress=False)
    assert max(r["frames"] for r in full["trajectories"]) > 4  # the cap has something to cut
    assert all(2 <= r["frames"] <= 4 for r in short["trajectories"])
    assert short["options"]["max_frames"] == 4
    # the same first hand-over state (later ones differ: a shorter drive draws fewer random numbers), and the
    # short drive is the start of the full one
    by_name = {r["name"]: r for r in full["trajectories"]}
    for r in (r for r in short["trajectories"] if r["name"].endswith("_h0")):
        a = np.load(tmp_path / "short" / r["name"] / "frames.npy")
        b = np.load(tmp_path / "full" / r["name"] / "frames.npy")
        assert by_name[r["name"]]["frames"] >= r["frames"]
        np.testing.assert_array_equal(a, b[: len(a)])


def test_onpolicy_refuses_bad_ranges(tmp_path):
    with pytest.raises(DatagenError, match="max_frames"):
        generate_onpolicy(DaggerConfig(model="random", max_frames=1, out=str(tmp_path / "x")), progress=False)
    with pytest.raises(DatagenError, match="min_length_m"):
        generate_onpolicy(DaggerConfig(model="random", min_length_m=5.0, max_length_m=3.0, out=str(tmp_path / "y")),
                          progress=False)


def test_onpolicy_collision_handovers_start_at_the_wall_and_differ(tmp_path):
    from pignav_demo.robot import World

    cfg = dict(model="random", scenes=[0], rollouts=3, handovers=3, max_steps=40, max_frames=6, image_size=32,
               handover_at="collision")
    a = generate_onpolicy(DaggerConfig(out=str(tmp_path / "a"), **cfg), progress=False)
    b = generate_onpolicy(DaggerConfig(out=str(tmp_path / "b"), **cfg), progress=False)
    assert a["trajectories"] == b["trajectories"] and len(a["trajectories"]) >= 3
    assert a["options"]["handover_at"] == "collision"
    world = World(0, image_size=32)
    try:
        starts = []
        for t in load_trajectories(tmp_path / "a"):
            x, y = t.positions[0]
            gap = float(world.grid.clearance_at(np.array([x]), np.array([y]))[0]) - world.robot_radius
            assert gap < 0.03, f"{t.name} starts {gap:.3f} m from contact: not a blocked-move state"
            starts.append((round(x, 3), round(y, 3)))
        assert len(set(starts)) == len(starts)  # each hand-over a new state, not the same frozen one again
    finally:
        world.close()


def test_onpolicy_refuses_bad_handover_options(tmp_path):
    with pytest.raises(DatagenError, match="handover_at"):
        generate_onpolicy(DaggerConfig(model="random", handover_at="sometimes", out=str(tmp_path / "x")),
                          progress=False)
    with pytest.raises(DatagenError, match="resume_after"):
        generate_onpolicy(DaggerConfig(model="random", resume_after=0, out=str(tmp_path / "y")), progress=False)
    with pytest.raises(DatagenError, match="rewind"):
        generate_onpolicy(DaggerConfig(model="random", rewind=-1, out=str(tmp_path / "z")), progress=False)


def test_onpolicy_rewind_hands_over_before_the_blocked_move(tmp_path):
    cfg = dict(model="random", scenes=[0], rollouts=3, handovers=3, max_steps=40, max_frames=6, image_size=32,
               handover_at="collision")
    generate_onpolicy(DaggerConfig(out=str(tmp_path / "at"), **cfg), progress=False)
    back = generate_onpolicy(DaggerConfig(out=str(tmp_path / "back"), rewind=3, **cfg), progress=False)
    again = generate_onpolicy(DaggerConfig(out=str(tmp_path / "again"), rewind=3, **cfg), progress=False)
    assert back["trajectories"] == again["trajectories"] and back["options"]["rewind"] == 3
    # the first hand-over of a rollout is reached the same way with and without rewind (later ones diverge anyway)
    first = {t.name: t.positions[0] for t in load_trajectories(tmp_path / "at")
             if t.name.split("#")[0].endswith("_h0")}
    moved = [t.name for t in load_trajectories(tmp_path / "back")
             if t.name in first and not np.allclose(first[t.name], t.positions[0])]
    assert moved  # some first hand-overs start from an earlier pose than the blocked move's


def test_onpolicy_near_goal_hands_over_on_the_final_approach(tmp_path):
    cfg = dict(model="oracle", scenes=[0], rollouts=4, handovers=3, max_steps=40, max_frames=16, image_size=32,
               min_length_m=2.0, max_length_m=4.0, handover_at="near-goal", near_radius=1.2, guard=True)
    a = generate_onpolicy(DaggerConfig(out=str(tmp_path / "a"), **cfg), progress=False)
    b = generate_onpolicy(DaggerConfig(out=str(tmp_path / "b"), **cfg), progress=False)
    assert a["trajectories"] == b["trajectories"] and a["options"]["guard"] is True
    # the oracle gets near every goal: a hand-over where it first comes within 1.2 m (more only where it slowed)
    assert {r["rollout"] for r in a["trajectories"]} == {0, 1, 2, 3} and len(a["trajectories"]) < 8
    for t in load_trajectories(tmp_path / "a"):
        left = float(np.linalg.norm(t.positions[0] - t.positions[-1]))  # the drive ends at the goal
        assert 0.5 - 0.1 < left <= 1.2 + 0.1, f"{t.name} starts {left:.2f} m from its goal"
        assert len(t.positions) <= 1.2 / 0.25 + 3


def test_onpolicy_near_radius_must_exceed_the_success_radius(tmp_path):
    with pytest.raises(DatagenError, match="near_radius"):
        generate_onpolicy(DaggerConfig(model="random", handover_at="near-goal", near_radius=0.4,
                                       out=str(tmp_path / "x")), progress=False)


def test_onpolicy_clearance_expert_labels_the_same_states(tmp_path):
    cfg = dict(model="random", scenes=[0], rollouts=2, handovers=1, min_steps=3, max_steps=3, image_size=32)
    tight = generate_onpolicy(DaggerConfig(out=str(tmp_path / "t"), **cfg), progress=False)
    clear = generate_onpolicy(DaggerConfig(out=str(tmp_path / "c"), clearance_weight=3.0, **cfg), progress=False)
    assert clear["options"]["clearance_weight"] == 3.0
    assert [r["name"] for r in tight["trajectories"]] == [r["name"] for r in clear["trajectories"]]
    t = {x.name.split("#")[0]: x for x in load_trajectories(tmp_path / "t")}
    c = {x.name.split("#")[0]: x for x in load_trajectories(tmp_path / "c")}
    for name in t:  # the policy drove the same way to the hand-over: the same first state
        np.testing.assert_allclose(t[name].positions[0], c[name].positions[0])
    # ...and the recorded drives from there are the clearance-keeping expert's, not the benchmark planner's
    assert any(len(t[n].positions) != len(c[n].positions) or not np.allclose(t[n].positions, c[n].positions)
               for n in t)
    with pytest.raises(DatagenError, match="preferred_clearance"):
        DaggerConfig(model="random", preferred_clearance=3.0, out=str(tmp_path / "x")).validate()


def test_onpolicy_context_prefix_holds_the_frames_before_the_hand_over(tmp_path):
    """--context-prefix K: each drive is the same as without it, preceded by the K frames the robot saw before
    the hand-over (blocked moves included); training reads those as context only, never as samples."""
    from pignav_sdk.train import NavDataset

    cfg = dict(model="random", scenes=[0], rollouts=2, handovers=3, max_steps=40, max_frames=6, image_size=32,
               handover_at="collision")
    plain = generate_onpolicy(DaggerConfig(out=str(tmp_path / "p"), **cfg), progress=False)
    ctx = generate_onpolicy(DaggerConfig(out=str(tmp_path / "c"), context_prefix=2, **cfg), progress=False)
    rows = {r["name"]: r for r in plain["trajectories"]}
    assert [r["name"] for r in ctx["trajectories"]] == list(rows)
    for r in ctx["trajectories"]:
        k = r["context_prefix"]
        assert 1 <= k <= 2 and r["frames"] == rows[r["name"]]["frames"] + k
        assert r["length_m"] == rows[r["name"]]["length_m"]  # the drive's own length
        a = np.load(tmp_path / "p" / r["name"] / "frames.npy")
        b = np.load(tmp_path / "c" / r["name"] / "frames.npy")
        assert np.array_equal(b[k:], a)  # the same expert drive after the prefix
    # the prefix is the robot's past: for a fully blocked move the last prefix frame is the drive's first view
    assert any(np.array_equal(np.load(tmp_path / "c" / r["name"] / "frames.npy")[r["context_prefix"] - 1],
                              np.load(tmp_path / "c" / r["name"] / "frames.npy")[r["context_prefix"]])
               for r in ctx["trajectories"])
    plain_ds = NavDataset([tmp_path / "p"], image_size=32, split="all", progress=False, cache=False)
    ctx_ds = NavDataset([tmp_path / "c"], image_size=32, split="all", progress=False, cache=False, context_frames=2)
    assert len(ctx_ds) == len(plain_ds)  # no prefix frame is a sample
    first = [i for i, (traj, t) in enumerate(ctx_ds.index) if t == ctx_ds.trajectories[traj].first_sample][:1]
    b = ctx_ds.batch(np.array(first), np.random.default_rng(0))
    k = ctx_ds.trajectories[ctx_ds.index[first[0]][0]].first_sample
    frames = np.load(tmp_path / "c" / ctx["trajectories"][0]["name"] / "frames.npy")
    ref = NavDataset([tmp_path / "c"], image_size=32, split="all", progress=False, cache=False)
    assert k == ctx["trajectories"][0]["context_prefix"] and len(frames) > k
    assert torch_equal_frames(b.context[0, 0], ref, frames[k - 1])


def torch_equal_frames(tensor, ds, frame):
    """Whether a preprocessed context frame is `frame` (uint8, at the dataset's size) preprocessed."""
    from pignav_sdk.preprocess import preprocess_images

    x, _ = preprocess_images(frame, ds.image_size, ds.preprocess)
    return bool((tensor == x[0]).all())


def test_onpolicy_context_prefix_is_the_robots_real_path_after_rewinds_and_resumes(tmp_path):
    """With rewinds and resumes into the expert's drives, each prefix still joins its drive without a jump: the
    poses are the ones the robot drove through, in order (at most one move of 0.25 m apart)."""
    cfg = dict(model="random", scenes=[0], rollouts=4, handovers=4, max_steps=40, max_frames=6, image_size=32,
               handover_at="collision", rewind=3, resume_after=2, context_prefix=3)
    meta = generate_onpolicy(DaggerConfig(out=str(tmp_path / "c"), **cfg), progress=False)
    assert len(meta["trajectories"]) >= 4
    import pickle

    for r in meta["trajectories"]:
        with open(tmp_path / "c" / r["name"] / "traj_data.pkl", "rb") as f:
            pos = pickle.load(f)["position"]
        k = r["context_prefix"]
        steps = np.linalg.norm(np.diff(pos[: k + 1], axis=0), axis=1)
        assert steps.max(initial=0) <= 0.25 + 1e-6, f"{r['name']}: a jump of {steps.max():.2f} m in its past"


def test_onpolicy_resume_finishes_an_interrupted_run(tmp_path, monkeypatch):
    import pignav_demo.dagger as dagger
    from pignav_demo.benchmark import RandomPolicy

    def files(root):
        return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}

    cfg = dict(model="random", scenes=[0], rollouts=3, handovers=2, max_steps=6, image_size=32)
    full = generate_onpolicy(DaggerConfig(out=str(tmp_path / "full"), **cfg), progress=False)
    real, calls = dagger._job, []

    def job(args):  # two rollouts finish, the third is killed half written
        if len(calls) == 2:
            (tmp_path / "cut" / "r0000_00002_h0").mkdir()
            (tmp_path / "cut" / "r0000_00002_h0" / "999.jpg").write_bytes(b"stray")
            raise KeyboardInterrupt
        calls.append(args)
        return real(args)

    monkeypatch.setattr(dagger, "_job", job)
    with pytest.raises(KeyboardInterrupt):
        generate_onpolicy(DaggerConfig(out=str(tmp_path / "cut"), **cfg), progress=False)
    monkeypatch.undo()
    with pytest.raises(DatagenError, match="--resume to finish"):
        generate_onpolicy(DaggerConfig(out=str(tmp_path / "cut"), **cfg), progress=False)
    with pytest.raises(DatagenError, match="other options"):
        generate_onpolicy(DaggerConfig(out=str(tmp_path / "cut"), **{**cfg, "handovers": 3}), progress=False,
                          resume=True)
    retrained = RandomPolicy()
    retrained.provenance = {"sha256": "f" * 64}  # the same model name, other weights
    monkeypatch.setattr(dagger, "load_policy", lambda name: retrained)
    with pytest.raises(DatagenError, match="weights changed"):
        generate_onpolicy(DaggerConfig(out=str(tmp_path / "cut"), **cfg), progress=False, resume=True)
    monkeypatch.undo()
    cut = generate_onpolicy(DaggerConfig(out=str(tmp_path / "cut"), **cfg), progress=False, resume=True)
    assert cut == full and full["weights_sha256"] is None  # the random policy has no weights
    assert full["generator"] == dagger.GENERATOR_VERSION
    assert files(tmp_path / "cut") == files(tmp_path / "full")  # byte for byte, the journal gone
