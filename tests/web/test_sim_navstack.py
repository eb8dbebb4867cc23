"""The web demo's navigation stack without a browser: Explore drives a (shortened) tour live and the worker
builds the map, topomap mode plans through it, the guard reports its decisions, and user mistakes are refused
with a message."""

from __future__ import annotations

import time

import pytest
from pignav_demo import explore, sim_loop
from pignav_demo.sim_loop import Simulation, make_policy, resolve_model

from pignav_sdk import PigNavConfig, Policy


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt") / "tiny"
    Policy.from_config(PigNavConfig(size="tiny", image_size=32, patch_size=8, depth=1), seed=0).save_pretrained(d)
    return d


def _until(sim: Simulation, cond, timeout: float = 30.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        f = sim.snapshot()
        if cond(f):
            return f
        time.sleep(0.02)
    f = sim.snapshot()
    raise AssertionError(f"timed out; status={f.status} message={f.message!r}")


def _short_tour(world, planner):
    tour = explore.plan_tour(world, planner)
    n = 70  # the corridor and the first room: enough for a graph, seconds to drive
    return explore.Tour(tour.poses[:n], tour.waypoints, tour.names)


def test_explore_builds_the_map_and_topomap_mode_plans_through_it(world, tiny_ckpt, tmp_path, monkeypatch):
    monkeypatch.setattr(sim_loop, "plan_tour", _short_tour)
    sim = Simulation(world, make_policy(resolve_model(str(tiny_ckpt))), model="tiny", step_hz=30.0,
                     map_dir=tmp_path)
    sim.start()
    try:
        sim.submit("goal", pose=(2.0, 4.2, 0.0))
        sim.submit("mode", mode="topomap")  # no map yet: starts exploring by itself
        f = _until(sim, lambda f: f.status == "exploring")
        assert f.mode == "topomap"
        sim.submit("click", origin=(5.0, 4.0, 10.0), direction=(0.0, 0.0, -1.0))
        f = _until(sim, lambda f: "wait for the map" in f.message or f.status != "exploring")
        f = _until(sim, lambda f: f.graph_nodes is not None)
        assert f.status == "idle" and "Map ready" in f.message
        assert len(f.graph_nodes) > 10 and f.graph_edges["consecutive"].shape[1:] == (2, 3)
        assert len(f.trail) == 70  # the tour was drawn as it was driven
        assert any(p.name.startswith("scene0-") for p in tmp_path.iterdir())  # cached for next time

        sim.submit("guard", on=True)
        sim.submit("random_goal")
        f = _until(sim, lambda f: f.steps >= 2 or f.status not in ("idle", "navigating"))
        f = _until(sim, lambda f: f.plan_points is not None)
        assert "map: at node" in f.nav_text and "guard:" in f.nav_text
        assert f.plan_current is not None and f.plan_points.shape[1] == 3
        assert f.guard and f.mode == "topomap"

        sim.submit("reset")
        sim.submit("explore")  # cached now: loads instead of driving
        f = _until(sim, lambda f: "loaded from the cache" in f.message)
        assert f.graph_version >= 2
    finally:
        sim.stop()


def test_topomap_mode_refuses_without_a_map_or_a_checkpoint(world, tmp_path):
    sim = Simulation(world, make_policy(resolve_model("oracle")), model="oracle", map_dir=tmp_path)
    sim.start()
    try:
        sim.submit("explore")
        f = _until(sim, lambda f: "Explore builds the map with a PIG-Nav checkpoint" in f.message)
        sim.submit("mode", mode="topomap")
        _until(sim, lambda f: "Explore builds the map" in f.message and f.mode == "topomap")
        sim.submit("random_goal")
        f = _until(sim, lambda f: "needs a map" in f.message)
        assert f.status == "idle"
        sim.submit("mode", mode="graph")
        _until(sim, lambda f: "Unknown mode" in f.message)
    finally:
        sim.stop()


def test_the_guard_can_start_on_and_reports_from_the_first_step(world, tiny_ckpt):
    sim = Simulation(world, make_policy(resolve_model(str(tiny_ckpt))), model="tiny", step_hz=30.0, guard=True)
    sim.start()
    try:
        assert sim.snapshot().guard
        sim.submit("random_goal")
        f = _until(sim, lambda f: f.steps >= 2 or f.status not in ("idle", "navigating"))
        assert "guard:" in f.nav_text and f.guard
        sim.submit("guard", on=False)
        f = _until(sim, lambda f: not f.guard)
        assert "Guard off" in f.message
    finally:
        sim.stop()
