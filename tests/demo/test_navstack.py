"""The navigation stack in the simulator: the exploration tour, the map cache, eval --mode topomap end to end,
and the guard stopping a straight-ahead policy before a wall."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from pignav_demo import explore
from pignav_demo.benchmark import (
    BenchmarkError,
    Episode,
    EpisodeRunner,
    Move,
    OraclePolicy,
    RandomPolicy,
    evaluate,
    sample_episodes,
    step_targets,
)
from pignav_demo.cli import main as cli_main
from pignav_demo.expert import Planner
from pignav_demo.navstack import (
    STEP_M,
    GuardedMotion,
    MapOracle,
    build_navstack,
    distance_scale,
    policy_fingerprint,
)

from pignav_sdk import PigNavConfig, Policy, TopoMap, TopoNavigator


@pytest.fixture(scope="module")
def tour(world, planner):
    return explore.plan_tour(world, planner)


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt") / "tiny"
    Policy.from_config(PigNavConfig(size="tiny", image_size=32, patch_size=8, depth=1), seed=0).save_pretrained(d)
    return d


def test_tour_is_deterministic_free_and_covers_every_room(world, planner, tour):
    again = explore.plan_tour(world, Planner(world.grid))
    np.testing.assert_array_equal(tour.poses, again.poses)
    assert tour.names == again.names
    desc = world.scene.description
    visited = {desc.room_at(x, y).name for x, y, _ in tour.poses}
    assert visited == {r.name for r in desc.rooms}
    assert set(tour.names) == {r.name for r in desc.rooms}  # a waypoint in every room
    assert all(world.is_free(x, y) for x, y, _ in tour.poses)
    # frames every <= 0.25 m of driving and <= 15 degrees of turning; back where it started
    steps = np.hypot(*np.diff(tour.poses[:, :2], axis=0).T)
    turns = np.abs((np.diff(tour.poses[:, 2]) + np.pi) % (2 * np.pi) - np.pi)
    assert steps.max() <= explore.SPACING + 1e-9 and turns.max() <= explore.TURN_STEP + 1e-9
    back = np.flatnonzero(np.hypot(*(tour.poses[1:, :2] - tour.poses[0, :2]).T) < 1e-9)
    assert len(back) > 0 and back[-1] > len(tour.poses) // 2  # back at the start, then the last lap east
    assert tour.poses[-1, 0] > tour.poses[0, 0] + 5.0 and abs(tour.poses[-1, 2]) < 0.3
    # map nodes: never more than 3 at one place (co-located chains stall the navigator)
    kp = tour.poses[explore.keyframes(tour.poses)]
    same = np.hypot(*np.diff(kp[:, :2], axis=0).T) < 1e-6
    runs = np.diff(np.flatnonzero(np.concatenate([[True], ~same, [True]])))
    assert runs.max() <= 3
    assert 30.0 < tour.length < 150.0


def test_tour_never_depends_on_episodes(world, planner, tour):
    # a pure function of the scene: sampling episodes (which fills the planner's caches) changes nothing
    sample_episodes(planner, 0, "hard", 2)
    np.testing.assert_array_equal(explore.plan_tour(world, planner).poses, tour.poses)


def _small_map(world, tour, policy, every: int = 8) -> TopoMap:
    keep = explore.keyframes(tour.poses)[::every]
    frames = [world.render(p) for p in tour.poses[keep]]
    return TopoMap.build(frames, tour.poses[keep], policy=policy, config=explore.build_config())


def test_map_cache_is_keyed_by_scene_and_checkpoint(world, tour, tiny_ckpt, tmp_path):
    policy = Policy.from_pretrained(tiny_ckpt)
    fp = policy_fingerprint(policy)
    assert fp == policy.provenance["sha256"]
    other = Policy.from_config(PigNavConfig(size="tiny", image_size=32, patch_size=8, depth=1), seed=1)
    assert policy_fingerprint(other) != fp and len(policy_fingerprint(other)) == 64
    # the same weights with a distance calibration build other maps: another key, back again without it
    calibrated = Policy.from_pretrained(tiny_ckpt)
    calibrated.distance_calibration = {"predicted": [0, 1], "true": [0, 0.5]}
    assert policy_fingerprint(calibrated) != fp and len(policy_fingerprint(calibrated)) == 64
    calibrated.distance_calibration = None
    assert policy_fingerprint(calibrated) == fp
    path = explore.map_cache_path(world, fp, tmp_path)
    assert path.parent == tmp_path and "scene0-" in path.name and fp[:16] in path.name
    small = _small_map(world, tour, policy)
    small.save(path)
    loaded, where, built = explore.load_or_build_map(world, policy, map_dir=tmp_path)
    assert (where, built, len(loaded)) == (path, False, len(small))


def test_eval_topomap_end_to_end_writes_mode_and_guard(world, tour, tiny_ckpt, tmp_path, capsys):
    policy = Policy.from_pretrained(tiny_ckpt)
    _small_map(world, tour, policy).save(explore.map_cache_path(world, policy_fingerprint(policy), tmp_path))
    out = tmp_path / "res.json"
    rc = cli_main(["eval", "--model", str(tiny_ckpt), "--level", "easy", "--episodes", "1", "--max-steps", "3",
                   "--mode", "topomap", "--map-dir", str(tmp_path), "--image-size", "32", "--json", str(out),
                   "--quiet"])
    assert rc == 0
    captured = capsys.readouterr()
    assert "mode: topomap (topological map + guard" in captured.out and "(cached)" in captured.out
    # a checkpoint other than the one the map's thresholds were tuned with: a note says how to put it on that scale
    assert "--reference pignav-sim-apt0" in captured.err and "; distances: raw)" in captured.out
    res = json.loads(out.read_text())
    assert res["config"]["mode"] == "topomap" and res["config"]["guard"] is True
    assert res["config"]["distance_scale"] == "raw"
    assert res["config"]["map"]["built"] is False and res["config"]["map"]["nodes"] > 10
    assert res["episodes"][0]["steps"] == 3
    assert sum(res["episodes"][0]["guard"].values()) == 3 and "replans" in res["episodes"][0]["navigator"]

    out2 = tmp_path / "direct.json"
    assert cli_main(["eval", "--model", "oracle", "--level", "easy", "--episodes", "1", "--guard",
                     "--image-size", "32", "--json", str(out2), "--quiet"]) == 0
    res2 = json.loads(out2.read_text())
    assert (res2["config"]["mode"], res2["config"]["guard"]) == ("direct", True)
    assert res2["levels"]["easy"]["sr"] == 1.0  # the guard does not stop the expert
    assert "mode: direct (policy alone + guard)" in capsys.readouterr().out


def test_topomap_mode_user_mistakes(world, tmp_path, capsys):
    with pytest.raises(BenchmarkError, match="maps need a PIG-Nav checkpoint"):
        build_navstack(RandomPolicy(), world, mode="topomap", map_dir=tmp_path)
    with pytest.raises(BenchmarkError, match="unknown mode"):
        build_navstack(OraclePolicy(), world, mode="graph")
    assert cli_main(["eval", "--model", "random", "--mode", "topomap", "--episodes", "1", "--map-dir",
                     str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "maps need a PIG-Nav checkpoint" in err[0]


def test_navigator_plugs_into_the_runner(world, tour, tiny_ckpt, planner):
    policy = Policy.from_pretrained(tiny_ckpt)
    nav = TopoNavigator(policy, _small_map(world, tour, policy))
    runner = EpisodeRunner(world, nav, planner=planner, max_steps=2, motion=GuardedMotion())
    ep = sample_episodes(planner, 0, "easy", 1)[0]
    res = runner.run(ep)
    assert res.steps == 2 and nav.state is not None and nav.state.goal_node is not None
    assert runner.last_output.state.path[-1] == nav.state.goal_node


class StraightAhead:
    """A policy that always says 'straight ahead' (10 waypoints 0.25 m apart along x)."""

    def step(self, obs, goal):
        k = np.arange(1, 11, dtype=np.float32)[:, None]
        return SimpleNamespace(waypoints=np.concatenate([0.25 * k, np.zeros((10, 2), np.float32)], 1),
                               distance=5.0)


def _wall_episode(world, planner):
    # corridor, facing its east end wall ~3 m ahead
    desc = world.scene.description
    corridor = next(r for r in desc.rooms if r.kind == "corridor")
    x, y = corridor.rect[2] - 3.2, (corridor.rect[1] + corridor.rect[3]) / 2
    return Episode(0, "easy", 0, (x, y, 0.0), (x - 2.0, y, 0.0), 2.0, np.array([[x, y], [x - 2, y]]))


def _guarded_run(world, planner, ep, motion, max_steps):
    """Drive `ep` with the straight-ahead policy through `motion`: (the guard's mode at each step, the runner)."""
    runner = EpisodeRunner(world, StraightAhead(), planner=planner, max_steps=max_steps, motion=motion)
    runner.reset(ep)
    modes = []
    while not runner.done:
        runner.step()
        modes.append(motion.last.mode)
    return modes, runner


def test_guard_stops_a_straight_ahead_policy_before_a_wall(world, planner):
    ep = _wall_episode(world, planner)
    direct = EpisodeRunner(world, StraightAhead(), planner=planner, max_steps=16).run(ep)
    assert direct.collisions > 0

    from dataclasses import replace

    from pignav_demo.navstack import sim_guard_config

    motion = GuardedMotion(replace(sim_guard_config(), steer_angle=0.0))  # stops only (steering: see below)
    runner = EpisodeRunner(world, StraightAhead(), planner=planner, max_steps=14, motion=motion)
    res = runner.run(ep)
    assert res.collisions == 0
    assert motion.last.mode == "stop" and motion.last.move.relative is not None
    assert world.clearance(*world.pose[:2]) > world.robot_radius + 0.1
    assert res.path_length > 2.0  # it did drive up to the wall


def test_guard_recovers_without_collisions(world, planner):
    from dataclasses import replace

    from pignav_demo.navstack import sim_guard_config

    ep = _wall_episode(world, planner)
    motion = GuardedMotion(replace(sim_guard_config(), stop_turn_speed=0.0))  # stops only: stuck, then recovery
    modes, runner = _guarded_run(world, planner, ep, motion, 30)
    assert "backup" in modes and "rotate" in modes
    assert runner.collisions == 0
    i = modes.index("backup")
    assert modes[i - 1] == "stop"  # stuck in front of the wall for stuck_time, then the recovery


def test_guard_turns_a_stopped_robot_away_from_the_wall(world, planner):
    ep = _wall_episode(world, planner)
    modes, runner = _guarded_run(world, planner, ep, GuardedMotion(), 30)  # the sim config turns at a stop
    yaws = [pose[2] for pose in runner.trajectory[1:]]
    assert "stop" in modes and runner.collisions == 0
    first = modes.index("stop")
    assert abs(yaws[first]) == pytest.approx(0.4, abs=1e-6)  # turned 0.8 rad/s x 0.5 s at the first stop
    assert "drive" in modes[first:] and "backup" not in modes  # drove on without needing a recovery


def test_step_targets_and_move_semantics():
    wps = np.array([[0.1, 0.0, 0.0], [0.3, 0.0, math.pi / 2]])
    t = step_targets(wps, 0.25)
    assert t.shape == (2, 3)
    np.testing.assert_allclose(t[-1, :2], [0.25, 0.0])
    np.testing.assert_allclose(t[-1, 2], 0.75 * math.pi / 2)
    assert step_targets(wps, 0.0).shape == (1, 3)
    assert Move(0.1).relative is None


def test_oracle_through_the_map_reaches_the_goal(world, tour, planner, tmp_path):
    """With perfect perception (the privileged map oracle) the map machinery alone succeeds: topomap mode's
    failures with a checkpoint are the model's."""
    oracle = MapOracle()
    oracle.attach(world, planner)
    keep = explore.keyframes(tour.poses)[::2]
    frames = [world.render(p) for p in tour.poses[keep]]
    oracle.register(frames, tour.poses[keep])
    topomap = TopoMap.build(frames, tour.poses[keep], policy=oracle, config=explore.build_config())
    assert topomap.info["num_closures"] > 0 and len(topomap.components()) == 1
    topomap.save(explore.map_cache_path(world, "oracle", tmp_path))
    res = evaluate(OraclePolicy(), scene=0, levels=("easy",), episodes=1, max_steps=40, world=world, progress=False,
                   mode="topomap", map_dir=str(tmp_path))
    assert res["config"]["mode"] == "topomap" and "oracle" in res["config"]
    assert res["levels"]["easy"]["sr"] == 1.0 and res["levels"]["easy"]["collisions"] == 0


def test_guard_steers_an_off_centre_robot_through_a_door(world, planner):
    from dataclasses import replace

    from pignav_demo.navstack import sim_guard_config

    door = world.scene.description.doors[0]  # in the corridor's north wall; 1.36 m wide
    start = (door.rect[0] + 0.42, door.rect[1] - 0.6, math.pi / 2)  # facing it, 0.26 m left of its middle
    goal = (start[0], start[1] + 2.0, math.pi / 2)
    ep = Episode(0, "easy", 0, start, goal, 2.0, np.array([start[:2], goal[:2]]))

    def run(config):
        modes, runner = _guarded_run(world, planner, ep, GuardedMotion(config), 12)
        return modes, runner.collisions, world.pose

    stop_only = replace(sim_guard_config(), steer_angle=0.0, stop_turn_speed=0.0)
    modes, collisions, pose = run(stop_only)
    assert modes[0] == "stop" and "steer" not in modes and pose[1] < door.rect[1]  # the jamb stops it
    modes, collisions, pose = run(sim_guard_config())
    assert modes[0] == "steer" and collisions == 0
    assert pose[1] > door.rect[3] + 0.5 and pose[0] > start[0]  # through, having steered toward the middle


def test_guarded_move_goes_straight_to_the_step_end(world, planner):
    """The guard checks the direction of the step's end; the move goes there in a straight line, not along a
    polyline that may curl (its first segment pointing somewhere the guard's zone never looked)."""
    room = next(r for r in world.scene.description.rooms if r.kind != "corridor")
    # the free cell with the most clearance in a room: every direction is clear for a step
    rows, cols = np.nonzero(planner.free)
    xs, ys = world.grid.cell_to_world(rows, cols)
    inside = (xs > room.rect[0]) & (xs < room.rect[2]) & (ys > room.rect[1]) & (ys < room.rect[3])
    k = int(np.argmax(np.where(inside, world.grid.clearance[rows, cols], -1.0)))
    start = (float(xs[k]), float(ys[k]), 0.0)
    world.set_pose(start)
    # forward 0.1 m, then curling back to the left: the step's end is 0.17 m away at ~100 degrees
    wps = np.array([[0.1, 0.0, 0.0], [0.1, 0.1, 1.0], [0.0, 0.15, 2.0], [-0.2, 0.2, 2.5]], np.float32)
    end = step_targets(wps, 0.25)[-1]
    motion = GuardedMotion()
    motion.begin_episode(world, None)
    move = motion.move(world, wps, 0.25, 0)
    assert motion.last.mode == "drive"
    assert motion.last.heading == pytest.approx(math.atan2(end[1], end[0]))
    assert move.relative is not None
    np.testing.assert_allclose(move.relative, end, atol=1e-6)


def test_eval_records_a_distance_calibration(tiny_ckpt, tmp_path):
    policy = Policy.from_pretrained(tiny_ckpt)
    policy.distance_calibration = {"predicted": [0, 1], "true": [0, 0.5]}
    calibrated = policy.save_pretrained(tmp_path / "calibrated")
    for ckpt, expected in ((tiny_ckpt, None), (calibrated, {"predicted": [0.0, 1.0], "true": [0.0, 0.5]})):
        out = tmp_path / f"{ckpt.name}.json"
        assert cli_main(["eval", "--model", str(ckpt), "--level", "easy", "--episodes", "1", "--max-steps", "2",
                         "--image-size", "32", "--json", str(out), "--quiet"]) == 0
        assert json.loads(out.read_text())["config"].get("distance_calibration") == expected


def test_distance_scale_says_which_metres_the_map_reads(tiny_ckpt):
    assert distance_scale(Policy.from_pretrained("pignav-sim-apt0")) == ("tuned", None)
    assert distance_scale(MapOracle(STEP_M)) == ("exact", None)
    policy = Policy.from_pretrained(tiny_ckpt)
    scale, note = distance_scale(policy)
    assert scale == "raw" and "--reference pignav-sim-apt0" in note
    policy.distance_calibration = {"predicted": [0, 1], "true": [0, 0.5]}
    scale, note = distance_scale(policy)
    assert scale == "calibrated" and "true metres" in note
    policy.distance_calibration = {"predicted": [0, 1], "true": [0, 0.5], "fit": {"onto_reference": "pignav-sim-apt0"}}
    assert distance_scale(policy) == ("onto pignav-sim-apt0", None)
    # the bundled weights with a calibration of their own are no longer the tuned scale
    tuned = Policy.from_pretrained("pignav-sim-apt0")
    tuned.distance_calibration = {"predicted": [0, 1], "true": [0, 2]}
    assert distance_scale(tuned)[0] == "calibrated"
