"""Session 18: where and what does the policy see when it pins itself for good?

Runs the first N benchmark episodes of a level and, for each failed one, keeps every distinct pose at which a move
was blocked at once (a pin). For each failure it reports the number of distinct pins, the steps left after the
last one, the obstacle touched there (the nearest box to the contact point: a wall, e.g. a door jamb, or a piece of
furniture) and the contact's bearing off the heading; and draws one row per failure: the map around the last pin
(driven path blue, shortest path green, pins red), the camera frame there and the goal image.

    V5=$(bash models/pignav-sim-apt0/eval/version.sh 5)   # version 5, from git
    python models/pignav-sim-apt0/eval/crop/pinned_views.py --model $V5 --episodes 25 \
        --json models/pignav-sim-apt0/eval/crop/pinned_views_v5_s0.json --png docs/img/pinned_views_v5.png
"""

import argparse
import json
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pignav_demo.benchmark import EpisodeRunner, load_policy, sample_episodes  # noqa: E402
from pignav_demo.diagnose import world_for  # noqa: E402
from pignav_demo.expert import Planner  # noqa: E402
from pignav_demo.plots import draw_scene  # noqa: E402
from pignav_demo.robot import CameraConfig  # noqa: E402
from pignav_demo.scene import ROBOT_RADIUS  # noqa: E402


def touched(scene, pose) -> tuple[str, float]:
    """(name of the box nearest the robot's outline, bearing of the contact off the heading in degrees)."""
    best = (math.inf, "", 0.0)
    for b in scene.description.boxes:
        if not b.obstacle or b.center[2] - b.size[2] / 2 > 0.7:  # above the robot
            continue
        x0, y0, x1, y1 = b.rect()
        px, py = min(max(pose[0], x0), x1), min(max(pose[1], y0), y1)  # nearest point of the footprint
        d = math.hypot(px - pose[0], py - pose[1])
        if d < best[0]:
            bearing = math.degrees(math.atan2(py - pose[1], px - pose[0]) - pose[2])
            best = (d, b.name or "box", (bearing + 180) % 360 - 180)
    return best[1], round(best[2], 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="pignav-sim-apt0")
    ap.add_argument("--scene", type=int, default=0)
    ap.add_argument("--level", default="easy")
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rows", type=int, default=4, help="failures drawn in the figure")
    ap.add_argument("--json", default=None)
    ap.add_argument("--png", default=None)
    args = ap.parse_args()
    policy = load_policy(args.model)
    world = world_for(args.scene, policy, CameraConfig().image_size)  # rendered as `pignav-demo eval` does
    failures, panels = [], []
    try:
        planner = Planner(world.grid)
        runner = EpisodeRunner(world, policy, planner=planner)
        for ep in sample_episodes(planner, args.scene, args.level, args.episodes, args.seed):
            runner.reset(ep)
            pins = []  # (pose, frame, step)
            while not runner.done:
                pose, obs = world.pose, world.render()
                info = runner.step(obs)
                new = not pins or math.hypot(*(pins[-1][0][:2] - pose[:2])) > 0.05
                if info["collided"] and info["moved"] < 0.01 and new:
                    pins.append((pose, obs, runner.steps - 1))
            r = runner.result()
            if r.success:
                continue
            row = {"episode": ep.index, "distinct_pins": len(pins), "steps": r.steps, "collisions": r.collisions}
            if pins:
                name, bearing = touched(world.scene, pins[-1][0])
                row.update({"last_pin_step": pins[-1][2], "steps_after_last_pin": r.steps - pins[-1][2],
                            "touched": name, "contact_bearing_deg": bearing,
                            "gap_m": round(float(world.grid.clearance_at(*pins[-1][0][:2])) - ROBOT_RADIUS, 3)})
                if len(panels) < args.rows:
                    panels.append((ep, r, pins, runner.goal_image))
            failures.append(row)
    finally:
        world.close()
    pinned = [f for f in failures if f["distinct_pins"]]
    out = {"model": args.model, "scene": args.scene, "level": args.level, "episodes": args.episodes,
           "failed": len(failures), "failed_with_a_pin": len(pinned),
           "steps_after_last_pin_median": float(np.median([f["steps_after_last_pin"] for f in pinned])) if pinned
           else None,
           "touched": {k: sum(f.get("touched") == k for f in pinned) for k in sorted({f["touched"] for f in pinned})},
           "contact_bearing_abs_deg_median": float(np.median([abs(f["contact_bearing_deg"]) for f in pinned]))
           if pinned else None,
           "failures": failures}
    print(json.dumps({k: v for k, v in out.items() if k != "failures"}, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    if args.png and panels:
        fig, axes = plt.subplots(len(panels), 3, figsize=(10, 3.3 * len(panels)), squeeze=False)
        for (ep, r, pins, goal_img), (a_map, a_obs, a_goal) in zip(panels, axes, strict=True):
            draw_scene(world.scene, a_map, labels=False)
            tr, sp = np.asarray(r.trajectory), ep.shortest_path
            a_map.plot(sp[:, 0], sp[:, 1], "--", color="tab:green", lw=1.5)
            a_map.plot(tr[:, 0], tr[:, 1], "-", color="tab:blue", lw=1.5)
            a_map.plot(*ep.goal[:2], "*", color="tab:red", ms=12)
            for p, _, _ in pins:
                a_map.add_patch(plt.Circle(p[:2], ROBOT_RADIUS, fill=False, color="tab:red", lw=1))
                a_map.arrow(p[0], p[1], 0.35 * math.cos(p[2]), 0.35 * math.sin(p[2]), width=0.03, color="tab:red")
            c = pins[-1][0]
            a_map.set_xlim(c[0] - 2.5, c[0] + 2.5)
            a_map.set_ylim(c[1] - 2.5, c[1] + 2.5)
            a_map.set_title(f"{ep.level} episode {ep.index}: pinned at step {pins[-1][2]} of {r.steps}", fontsize=9)
            a_obs.imshow(pins[-1][1])
            a_obs.set_title("camera at the pin", fontsize=9)
            a_goal.imshow(goal_img)
            a_goal.set_title("goal image", fontsize=9)
            for a in (a_obs, a_goal):
                a.axis("off")
        fig.tight_layout()
        fig.savefig(args.png, dpi=80)
        plt.close(fig)


if __name__ == "__main__":
    main()
