"""The web demo over its websocket: clicks set goals through the same code path as the browser's."""

from __future__ import annotations

import time

import pytest


def _wait_idle(demo, timeout=20.0):
    """Wait until no episode is running (so each test starts from a known state)."""
    t_end = time.monotonic() + timeout
    while demo.sim.snapshot().status == "navigating" and time.monotonic() < t_end:
        time.sleep(0.05)


def test_click_on_floor_sets_goal_and_robot_reaches_it(demo_server, connect, web):
    _wait_idle(demo_server)
    client = connect()
    client.wait_for_text("Status:")  # the page's panel arrived
    start = demo_server.sim.world.pose
    origin, direction, goal_xy = web.floor_goal_ray(demo_server)
    client.click(origin, direction)
    client.wait_for_text("Goal set at", timeout=20)
    txt = client.wait_for_text("Status: reached", timeout=40)
    assert "SPL 1.00" in txt  # the expert drives the shortest path
    assert "Reached the goal in" in txt
    end = demo_server.sim.world.pose
    assert web.dist(end, goal_xy) <= 0.5 + 1e-6
    assert web.dist(end, start) > 1.0
    robot = client.positions("/robot")
    # streamed as it drove, not only at the start and the end (a 1 m goal takes 4 steps; 9 updates on a slow machine)
    assert len(robot) > 4, "the page got too few pose updates"
    assert web.dist(robot[-1], start) > 1.0  # what the page shows moved too
    # the panel shows predicted vs true distance and goal pose
    assert "distance to goal" in txt and "goal pose (robot frame)" in txt


def test_click_on_wall_is_refused_with_a_message(demo_server, connect, web):
    _wait_idle(demo_server)
    client = connect()
    client.wait_for_text("Status:")
    episodes = demo_server.sim.snapshot().episodes
    client.click(*web.wall_ray(demo_server))
    client.wait_for_text("That click hit a wall", timeout=10)
    deadline = time.monotonic() + 5
    while not client.notifications and time.monotonic() < deadline:
        time.sleep(0.05)
    assert any("Goal refused" in n for n in client.notifications)
    assert demo_server.sim.snapshot().episodes == episodes  # no episode started


def test_click_at_the_sky_is_refused(demo_server, connect, web):
    _wait_idle(demo_server)
    client = connect()
    client.wait_for_text("Status:")
    client.click((5.0, 5.0, 3.0), (0.0, 1.0, 0.2))
    client.wait_for_text("does not point at the floor", timeout=10)


def test_two_tabs_see_the_same_world_and_closing_one_mid_episode_is_harmless(demo_server, connect, web):
    _wait_idle(demo_server)
    a, b = connect(), connect()
    a.wait_for_text("Status:")
    b.wait_for_text("Status:")
    origin, direction, _ = web.floor_goal_ray(demo_server, seed=1)
    a.click(origin, direction)
    b.wait_for_text("Goal set at", timeout=20)  # tab b sees tab a's goal
    a.close()  # tab a goes away mid-episode
    txt = b.wait_for_text("Status: reached", timeout=40)
    assert "Reached the goal" in txt
    assert demo_server.sim.error_count == 0


class _Exploding:
    def step(self, obs, goal):
        raise RuntimeError("boom (test)")


def test_policy_exception_stops_robot_shows_error_and_server_keeps_serving(demo_server, connect, web):
    _wait_idle(demo_server)
    client = connect()
    client.wait_for_text("Status:")
    worker = demo_server.sim.worker
    good = worker.policy
    worker.policy = _Exploding()
    try:
        before = demo_server.sim.world.pose
        client.click(*web.floor_goal_ray(demo_server, seed=2)[:2])
        txt = client.wait_for_text("Policy error, robot stopped: RuntimeError: boom (test)", timeout=20)
        assert "error (robot stopped)" in txt
        time.sleep(0.5)
        assert web.dist(demo_server.sim.world.pose, before) < 1e-9  # zero velocity: it did not move
    finally:
        worker.policy = good
    # still serving: a new goal works
    client.click(*web.floor_goal_ray(demo_server, seed=3)[:2])
    client.wait_for_text("Status: reached", timeout=40)


@pytest.mark.parametrize("button", ["random_goal"])
def test_random_goal_and_reset(demo_server, connect, web, button):
    _wait_idle(demo_server)
    client = connect()
    client.wait_for_text("Status:")
    demo_server.sim.submit(button)  # what the "Random goal" button's callback does
    client.wait_for_text("Goal set at", timeout=20)
    demo_server.sim.submit("reset")
    client.wait_for_text("Robot reset", timeout=20)
    assert web.dist(demo_server.sim.world.pose, demo_server.sim.start_pose) < 1e-9
    assert "Status: idle" in client.text()


def test_without_a_bundled_model_the_page_says_so_and_the_expert_drives(monkeypatch, web):
    from pignav_demo import sim_loop
    from pignav_demo.serve import DemoServer

    monkeypatch.setattr(sim_loop, "list_pretrained", lambda: [])
    demo = DemoServer(model=None, port=0)
    try:
        assert demo.spec.kind == "oracle"
        client = web.ViserTestClient(demo.port)
        try:
            txt = client.wait_for_text("No trained model is bundled with this install", timeout=20)
            assert "model `oracle`" in txt
        finally:
            client.close()
    finally:
        demo.close()
