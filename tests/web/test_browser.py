"""The web demo in a real browser: Debian's chromium driven by Playwright (no browser download).

Loads the page, waits for the scene, clicks the floor (a pixel chosen by projecting a free floor point
through the browser's own camera, as reported to the server), and checks from the page's text that an episode
started toward that goal (its status and shortest path) and that the robot moved. Saves a screenshot under
``artifacts/web/``.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--enable-unsafe-swiftshader", "--disable-background-networking",
                 "--no-first-run", "--disable-gpu", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "web"

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not os.path.exists(CHROMIUM), reason=f"{CHROMIUM} not installed "
                                 "(apt-get install chromium; .ci/run does)")]


def _quat_matrix(wxyz) -> np.ndarray:
    w, x, y, z = wxyz
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _pick_floor_pixel(demo, camera, *, width: float, height: float, seed: int = 0):
    """A canvas pixel whose click ray (through the browser's camera) lands on free, reachable floor."""
    from pignav_demo.serve_goal import GoalPick, goal_from_click

    R = _quat_matrix(camera.wxyz)  # R_world_camera, OpenCV convention (+z forward, +x right, +y down)
    pos = np.asarray(camera.position, float)
    f = (height / 2) / math.tan(camera.fov / 2)  # fov is vertical
    sim, rng = demo.sim, np.random.default_rng(seed)
    here = sim.world.pose[:2]
    for _ in range(2000):
        xy = sim.planner.sample_free(rng)
        if not 2.0 <= sim.planner.geodesic_distance(here, xy) <= 5.0:
            continue
        pc = R.T @ (np.array([xy[0], xy[1], 0.0]) - pos)
        if pc[2] <= 0.1:
            continue
        u, v = f * pc[0] / pc[2] + width / 2, f * pc[1] / pc[2] + height / 2
        # stay clear of the side panel (right) and of viser's notifications (top left)
        if not (0.3 * width < u < width - 480 and 0.25 * height < v < height - 40):
            continue
        ray = R @ np.array([(u - width / 2) / f, (v - height / 2) / f, 1.0])
        if isinstance(goal_from_click(pos, ray, sim.world.scene.description, sim.planner.is_plannable), GoalPick):
            return u, v, xy
    raise AssertionError("no clickable floor pixel in view")


def test_page_loads_click_floor_sets_goal_and_robot_moves(demo_server):
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    start = demo_server.sim.world.pose
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 850})
            page.goto(demo_server.url, timeout=60_000)
            canvas = page.locator("canvas").first
            canvas.wait_for(timeout=60_000)
            page.get_by_text("Status: idle").first.wait_for(timeout=60_000)
            # the browser reports its camera once the 3D view is up
            deadline = time.monotonic() + 60
            while not demo_server.server.get_clients() and time.monotonic() < deadline:
                time.sleep(0.1)
            client = next(iter(demo_server.server.get_clients().values()))
            time.sleep(1.0)  # let the scene's meshes arrive and render once
            # On a busy machine the browser may report its camera before the first frame settles (or the click
            # reaches the page before its handlers), and that click sets no goal: try again, each time with the
            # camera it reports then and another floor point (2 of 6 runs failed with a single click).
            for attempt in range(3):
                box = canvas.bounding_box()
                cam = client.camera
                u, v, goal_xy = _pick_floor_pixel(demo_server, cam, width=cam.image_width, height=cam.image_height,
                                                  seed=attempt)  # fmt: skip
                page.mouse.click(box["x"] + u * box["width"] / cam.image_width,
                                 box["y"] + v * box["height"] / cam.image_height)
                try:
                    # the page says an episode started: its status leaves "idle" for good ("Goal set at ..." is
                    # shown too, but the next message replaces it, and a software-rendered page busy with WebGL
                    # may paint only the later one: the oracle reaches a 3 m goal in about 3 s)
                    page.wait_for_function(
                        "() => /Status: (navigating|reached)/.test(document.body.innerText)", timeout=15_000)
                    break
                except Exception:  # noqa: BLE001 - playwright's TimeoutError; the last try re-raises
                    if attempt == 2:
                        raise
                    time.sleep(2.0)
            page.wait_for_function(
                "() => /driven [1-9][0-9]*\\.[0-9]+ m|driven 0\\.[1-9]/.test(document.body.innerText)",
                timeout=30_000)
            time.sleep(0.5)
            page.screenshot(path=str(ARTIFACTS / "demo_click_floor.png"))
            text = page.inner_text("body")
        finally:
            browser.close()
    assert "Status: navigating" in text or "Status: reached" in text
    frame = demo_server.sim.snapshot()
    assert f"shortest {frame.geodesic:.2f} m" in text  # the page shows this episode (the clicked goal's path)
    moved = demo_server.sim.world.pose
    assert math.hypot(moved[0] - start[0], moved[1] - start[1]) > 0.1
    goal = frame.goal_pose
    assert math.hypot(goal[0] - goal_xy[0], goal[1] - goal_xy[1]) < 0.3  # the goal is where we clicked
    assert (ARTIFACTS / "demo_click_floor.png").stat().st_size > 10_000
