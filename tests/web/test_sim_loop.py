"""The demo's simulation thread without a browser: model resolution, a real (random-init) Policy driving,
model switching, and the stuck rule."""

from __future__ import annotations

import time

import numpy as np
import pytest
from pignav_demo import sim_loop
from pignav_demo.robot import World
from pignav_demo.sim_loop import ModelSpecError, Simulation, make_policy, resolve_model

from pignav_sdk import PigNavConfig, Policy


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt") / "tiny"
    cfg = PigNavConfig(size="tiny", image_size=64, patch_size=8, depth=2)
    Policy.from_config(cfg, seed=0).save_pretrained(d)
    return d


@pytest.fixture(scope="module")
def world():
    w = World(0, image_size=64)
    yield w
    w.close()


def test_resolve_model_fallbacks_and_errors(monkeypatch, tiny_ckpt):
    monkeypatch.setattr(sim_loop, "list_pretrained", lambda: [])
    spec = resolve_model(None)
    assert spec.kind == "oracle" and "No trained model is bundled" in spec.notice
    monkeypatch.setattr(sim_loop, "list_pretrained", lambda: ["other-ckpt"])
    spec = resolve_model(None)
    assert (spec.kind, spec.name) == ("policy", "other-ckpt") and "not bundled" in spec.notice
    monkeypatch.setattr(sim_loop, "list_pretrained", lambda: ["other-ckpt", "pignav-sim-apt0"])
    assert resolve_model(None) == sim_loop.ModelSpec("policy", "pignav-sim-apt0")
    assert resolve_model("oracle").kind == "oracle" and resolve_model("random").kind == "random"
    assert resolve_model(str(tiny_ckpt)).kind == "policy"
    with pytest.raises(ModelSpecError, match="other-ckpt, pignav-sim-apt0, oracle, random"):
        resolve_model("no-such-model")


def _run_until(sim: Simulation, cond, timeout: float = 20.0) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond(sim.snapshot()):
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out; state: status={sim.snapshot().status} message={sim.snapshot().message!r}")


def test_random_init_policy_drives_and_predictions_reach_the_view(world, tiny_ckpt):
    policy = make_policy(resolve_model(str(tiny_ckpt)))
    assert isinstance(policy, Policy)
    frames = []

    class View:
        def push(self, f):
            frames.append((f.t, f.robot_pose.copy(), f.pred_version))

    sim = Simulation(world, policy, model="tiny", view=View(), step_hz=30.0)
    sim.start()
    try:
        start = world.pose.copy()
        goal = np.array([start[0] + 2.5, start[1], 0.0])
        if not sim.planner.is_plannable(goal[0], goal[1]):
            goal = np.array([start[0] - 2.5, start[1], np.pi])
        sim.submit("goal", pose=goal)
        _run_until(sim, lambda f: f.steps >= 5 or f.status not in ("idle", "navigating"))
        f = sim.snapshot()
        assert f.steps >= 1
        assert f.pred_waypoints is not None and f.pred_waypoints.shape == (10, 3)
        assert f.pred_global_path is not None and f.pred_global_path.shape == (10, 3)
        assert f.readouts["pred_distance"] is not None and f.readouts["true_distance"] > 0
        assert len(f.readouts["pred_relative_pose"]) == 3
        assert f.goal_image is not None and f.goal_image.shape == (64, 64, 3)
        assert f.obs_image is not None and f.obs_image.shape == (64, 64, 3)
        st = sim.stats()
        assert st["policy_hz"] > 0 and st["latency_ms"] > 0
        assert len(frames) > 10 and frames[-1][2] > 0
    finally:
        sim.stop()


def test_model_switch_and_bad_model_name_keep_running(world, tiny_ckpt):
    sim = Simulation(world, make_policy(resolve_model("oracle")), model="oracle")
    sim.start()
    try:
        sim.submit("model", name="no-such-model")
        _run_until(sim, lambda f: "is not a bundled checkpoint" in f.notice)
        sim.submit("model", name=str(tiny_ckpt))
        _run_until(sim, lambda f: f.model == str(tiny_ckpt) and "loaded" in f.notice)
        assert isinstance(sim.worker.policy, Policy)
        sim.submit("pause", paused=True)
        _run_until(sim, lambda f: f.paused)
    finally:
        sim.stop()


def test_model_switch_renders_the_camera_the_model_was_trained_with(tmp_path):
    from pignav_demo.robot import CameraConfig

    wide = CameraConfig(image_size=64, hfov_deg=120.0, forward_m=-0.3)  # behind the centre, as version 6
    ckpt = Policy.from_config(PigNavConfig(size="tiny", image_size=64, patch_size=8, depth=2), seed=0)
    ckpt.save_pretrained(tmp_path / "wide", provenance={"camera": wide.to_dict()})
    w = World(0, image_size=64)
    sim = Simulation(w, make_policy(resolve_model("oracle")), model="oracle")
    sim.start()
    try:
        standard = w.camera
        sim.submit("pause", paused=True)  # the episode stays under way while the model changes
        sim.submit("random_goal")
        _run_until(sim, lambda f: f.goal_image is not None and f.status == "navigating")
        before = sim.snapshot().goal_image.copy()
        sim.submit("model", name=str(tmp_path / "wide"))
        _run_until(sim, lambda f: f.camera_version == 1 and "loaded" in f.notice)
        f = sim.snapshot()
        assert w.camera == wide and f.camera == wide
        assert "Camera now 120 deg field of view, 0.3 m behind the robot's centre, 0.55 m up" in f.notice
        assert f.status == "navigating"  # the running episode's goal image, re-rendered through the new camera
        assert not np.array_equal(f.goal_image, before)
        sim.submit("model", name="oracle")  # no recorded camera: back to the standard one
        _run_until(sim, lambda f: f.camera_version == 2)
        assert w.camera == standard
    finally:
        sim.stop()
        w.close()


def test_stuck_rule():
    still = [(1.0, 1.0, 0.0)] * (sim_loop.STUCK_WINDOW + 1)
    assert sim_loop._is_stuck(still)
    moving = [(0.25 * i, 0.0, 0.0) for i in range(sim_loop.STUCK_WINDOW + 1)]
    assert not sim_loop._is_stuck(moving)
    assert not sim_loop._is_stuck(still[:3])


def test_pause_holds_the_robot_and_unpause_resumes(world):
    sim = Simulation(world, make_policy(resolve_model("oracle")), model="oracle", step_hz=20.0)
    sim.start()
    try:
        sim.submit("random_goal")
        _run_until(sim, lambda f: f.status == "navigating" and f.steps >= 2)
        sim.submit("pause", paused=True)
        _run_until(sim, lambda f: f.paused)
        time.sleep(0.3)  # a step in flight may still land
        steps = sim.snapshot().steps
        time.sleep(0.5)
        assert sim.snapshot().steps == steps and sim.snapshot().status == "navigating"
        sim.submit("pause", paused=False)
        _run_until(sim, lambda f: f.steps > steps or f.status == "reached")
    finally:
        sim.stop()
