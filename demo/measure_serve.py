"""Measure the web demo's policy rate and pose-update rate with a browser connected (and take a screenshot).

    python -m pignav_demo.measure_serve [--model NAME_OR_DIR | --random-init SIZE] [--seconds 30]
                                        [--no-browser] [--screenshot docs/img/demo_page.png]

Starts the demo on a free local port, opens it in Debian's chromium (headless, software WebGL, on this same
machine: the pessimistic case, the browser competes with the simulation for the CPU), drives the robot to a
sequence of goals (each 5-10 m away) for ``--seconds`` and prints the medians:

- policy rate: 1 / median interval between two finished policy steps (Hz), while navigating;
- pose-update rate: 1 / median interval between two robot poses pushed to the page (Hz), while moving;
- inference latency (median ms) and the simulation tick's cost.

``--random-init SIZE`` measures a randomly initialised PIG-Nav model of that size (tiny / small / base) at
``--image-size`` pixels: the cost of a real checkpoint of that shape (its weights do not change the speed).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time

import numpy as np

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--enable-unsafe-swiftshader", "--disable-background-networking",
                 "--no-first-run", "--disable-gpu", "--disable-component-update", "--disable-sync"]


def _long_goal(sim, rng, lo: float = 5.0, hi: float = 10.0) -> np.ndarray:
    here = sim.world.pose[:2]
    for _ in range(200):
        xy = sim.planner.sample_free(rng)
        d = sim.planner.geodesic_distance(here, xy)
        if lo <= d <= hi:
            path = sim.planner.shortest_path(here, xy)
            v = path[-1] - path[-2]
            return np.array([xy[0], xy[1], float(np.arctan2(v[1], v[0]))])
    return sim._random_goal()


def _close_notifications(page) -> None:
    """Close viser's "software WebGL" notice (it covers a corner of the view in a headless browser)."""
    page.evaluate("() => document.querySelectorAll('.mantine-Notification-closeButton').forEach(b => b.click())")


def _screenshot_mid_episode(sim, view, page, path: str, rng) -> None:
    """A long episode at 2 steps/s; the picture is taken while the robot is on its way."""
    view.sld_speed.value = 2  # the page's speed slider (its callback sets the simulation's step rate)
    sim.submit("goal", pose=_long_goal(sim, rng, 9.0, 14.0))
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end:
        snap = sim.snapshot()
        if snap.status == "navigating" and snap.steps >= 6:
            break
        time.sleep(0.05)
    _close_notifications(page)
    time.sleep(0.5)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    page.screenshot(path=path)
    sim.submit("reset")


def measure(model: str | None, *, seconds: float, browser: bool, screenshot: str | None, step_hz: float,
            seed: int = 0) -> dict:
    from .serve import DemoServer

    demo = DemoServer(model=model, scene=0, host="127.0.0.1", port=0, step_hz=step_hz)
    pw = chromium = page = None
    try:
        if browser:
            if not os.path.exists(CHROMIUM):
                raise SystemExit(f"{CHROMIUM} is not installed (apt-get install chromium), or pass --no-browser")
            from playwright.sync_api import sync_playwright

            pw = sync_playwright().start()
            chromium = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = chromium.new_page(viewport={"width": 1400, "height": 850})
            page.goto(demo.url, timeout=60_000)
            page.locator("canvas").first.wait_for(timeout=60_000)
            page.get_by_text("Status: idle").first.wait_for(timeout=60_000)
            time.sleep(2.0)
            _close_notifications(page)
        sim, rng = demo.sim, np.random.default_rng(seed)
        if screenshot is not None and page is not None:
            _screenshot_mid_episode(sim, demo.view, page, screenshot, rng)
            demo.view.sld_speed.value = step_hz
            time.sleep(0.5)
        sim.reset_stats()
        t_end = time.monotonic() + seconds
        episodes = 0
        while time.monotonic() < t_end:
            if sim.snapshot().status != "navigating":
                sim.submit("goal", pose=_long_goal(sim, rng))
                episodes += 1
                time.sleep(0.3)
            time.sleep(0.05)
        st = sim.stats()
        return {"model": demo.spec.name, "browser": bool(browser), "seconds": seconds, "episodes": episodes,
                "policy_hz_median": round(st["policy_hz"], 2), "pose_hz_median": round(st["pose_hz"], 2),
                "policy_hz_mean": round(st["policy_hz_mean"], 2), "pose_hz_mean": round(st["pose_hz_mean"], 2),
                "inference_ms_median": round(st["latency_ms"], 1), "tick_ms_median": round(st["tick_ms"], 2),
                "policy_steps": st["policy_samples"], "pose_updates": st["pose_samples"],
                "image_size": demo.world.camera.image_size, "max_step_hz": step_hz,
                "cpus": os.cpu_count(), "loadavg_1min_at_end": round(os.getloadavg()[0], 2),
                "machine": platform.processor() or platform.machine()}
    finally:
        if chromium is not None:
            chromium.close()
        if pw is not None:
            pw.stop()
        demo.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pignav_demo.measure_serve", description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--model", default=None, help="as for pignav-demo serve (default: its default)")
    g.add_argument("--random-init", default=None, choices=["tiny", "small", "base"],
                   help="measure a randomly initialised model of this size")
    p.add_argument("--image-size", type=int, default=96, help="model input for --random-init (default 96)")
    p.add_argument("--patch-size", type=int, default=16, help="patch size for --random-init (default 16)")
    p.add_argument("--depth", type=int, default=None, help="encoder depth for --random-init (default: the size's)")
    p.add_argument("--seconds", type=float, default=30.0, help="how long to drive (default 30)")
    p.add_argument("--max-step-hz", type=float, default=10.0, help="the page's speed setting (default 10)")
    p.add_argument("--no-browser", action="store_true", help="measure without a browser connected")
    p.add_argument("--screenshot", default=None, help="save a screenshot of the page mid-episode here")
    p.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        model = args.model
        if args.random_init:
            from pignav_sdk import PigNavConfig, Policy

            extra = {} if args.depth is None else {"depth": args.depth}
            cfg = PigNavConfig(size=args.random_init, image_size=args.image_size, patch_size=args.patch_size, **extra)
            model = os.path.join(tmp, f"random-{args.random_init}")
            Policy.from_config(cfg, seed=0).save_pretrained(model)
        res = measure(model, seconds=args.seconds, browser=not args.no_browser, screenshot=args.screenshot,
                      step_hz=args.max_step_hz)
    if args.random_init:
        depth = "" if args.depth is None else f", depth {args.depth}"
        res["model"] = f"random-init {args.random_init} ({args.image_size} px, patch {args.patch_size}{depth})"
    print(json.dumps(res, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
