"""Session 25: can the model fit the expert at its own pins at all? A capacity check, not a recipe.

`label_modes.py` found that at version 6's pins the expert's way out is one clear direction, and that round 2,
trained on version 6's blocked moves on other tasks, pins itself at the same poses. This asks whether the model
learns the way out when it is shown those very states: `make` records expert drives (the clearance-keeping expert,
the rear camera, up to 10 frames) from each pin of a `label_modes.py` JSON and from poses within 10 cm and 10
degrees of it, toward the episode's goal, for the pins of the episodes given by `--show` only; a fine-tune on them
(beside the usual data) follows; `check` renders each pin of the JSON, shown or not, and reports the model's first
waypoint there: its angle to the expert's mean way out and whether it is blocked at once. These are benchmark
states: a model fine-tuned on them is a diagnostic and is never bundled or scored as a result.

    python models/pignav-sim-apt0/eval/modes/pin_fit.py make models/pignav-sim-apt0/eval/modes/label_modes_v6_s0.json \
        data/pinfit --show 2 9 11 13 --drives 60
    python models/pignav-sim-apt0/eval/modes/pin_fit.py check models/pignav-sim-apt0/eval/modes/label_modes_v6_s0.json \
        --model pignav-sim-apt0 --show 2 9 11 13
"""

import argparse
import json
import math
from pathlib import Path

import numpy as np
from label_modes import blocked_at_once  # the script beside this one (run as a file)
from pignav_demo.benchmark import load_policy, sample_episodes
from pignav_demo.datagen import DatagenConfig, Trajectory, drive_expert, write_dataset_json, write_trajectory
from pignav_demo.diagnose import world_for
from pignav_demo.expert import Planner
from pignav_demo.robot import World

REAR = {"camera_hfov_deg": 120.0, "camera_forward_m": -0.35, "camera_height_m": 0.55}


def episodes_by_index(planner, level, n):
    return {ep.index: ep for ep in sample_episodes(planner, 0, level, n, 0)}


def make(args) -> None:
    src = json.loads(Path(args.pins).read_text())
    cfg = DatagenConfig(out=str(args.out), max_frames=10, clearance_weight=3.0, preferred_clearance=0.3,
                        recovery_prob=0.0, seed=args.seed, **REAR)
    out = Path(args.out)
    if (out / "dataset.json").exists():
        print(f"{out} exists; nothing to do")
        return
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    world = World(0, camera=cfg.camera)
    rows = []
    try:
        planner = Planner(world.grid, clearance_weight=3.0, preferred_clearance=0.3)
        eps = episodes_by_index(Planner(world.grid), src["level"], src["episodes"])
        for pin in src["per_pin"]:
            if pin["episode"] not in args.show:
                continue
            goal = eps[pin["episode"]].goal[:2]
            made = 0
            while made < args.drives:
                x, y, yaw = pin["pose"]
                if made:  # the first drive starts at the pin itself
                    r, t = 0.10 * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
                    x, y, yaw = x + r * math.cos(t), y + r * math.sin(t), yaw + math.radians(rng.uniform(-10, 10))
                if world.grid.clearance_at(np.array([x]), np.array([y]))[0] <= world.robot_radius:
                    continue
                world.set_pose((x, y, yaw), check=False)
                pos, yaws, frames, _ = drive_expert(world, planner, cfg, rng, goal)
                if len(frames) < 2:
                    made += 1
                    continue
                name = f"s0000_t{len(rows):05d}"
                write_trajectory(Trajectory(name, 0, pos, yaws, frames, np.asarray(goal), False, False, True), out)
                length = float(np.sum(np.hypot(*np.diff(pos, axis=0).T)))
                rows.append({"name": name, "scene": 0, "index": len(rows), "frames": int(len(frames)),
                             "length_m": round(length, 4), "contact_start": True, "drift": False,
                             "perturbed_start": False, "pin_episode": pin["episode"]})
                made += 1
    finally:
        world.close()
    meta = write_dataset_json(out, cfg, rows, trajectories_per_scene=len(rows), seed=args.seed,
                              pins_from=str(args.pins), shown_episodes=sorted(args.show))
    print(f"wrote {len(rows)} drives, {meta['num_frames']} frames to {out}")


def check(args) -> None:
    from pignav_demo.benchmark import waypoints_from

    src = json.loads(Path(args.pins).read_text())
    policy = load_policy(args.model)
    world = world_for(0, policy, 96)
    rows = []
    try:
        eps = episodes_by_index(Planner(world.grid), src["level"], src["episodes"])
        for pin in src["per_pin"]:
            ep = eps[pin["episode"]]
            obs, goal = world.render(tuple(pin["pose"])), world.render_goal(ep.goal)
            wp = waypoints_from(policy.step(obs, goal))[0]
            d = math.atan2(wp[1], wp[0])
            blocked = blocked_at_once(world, pin["pose"], d)
            err = abs((math.degrees(d) - pin["mean_label_deg"] + 180) % 360 - 180)
            rows.append({"episode": pin["episode"], "shown": pin["episode"] in args.show,
                         "policy_deg": round(math.degrees(d), 1), "expert_mean_deg": pin["mean_label_deg"],
                         "error_deg": round(err, 1), "blocked": bool(blocked)})
    finally:
        world.close()
    out = {"model": str(args.model), "pins_from": str(args.pins), "shown_episodes": sorted(args.show), "pins": rows}
    for shown in (True, False):
        sel = [r for r in rows if r["shown"] == shown]
        if sel:
            out["shown" if shown else "held_out"] = {
                "pins": len(sel), "error_deg_median": float(np.median([r["error_deg"] for r in sel])),
                "blocked": int(sum(r["blocked"] for r in sel))}
    print(json.dumps(out, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("make", help="expert drives from the shown pins")
    m.add_argument("pins", help="a label_modes.py JSON")
    m.add_argument("out", help="dataset folder to write")
    m.add_argument("--show", type=int, nargs="+", required=True, help="episode indices whose pins are shown")
    m.add_argument("--drives", type=int, default=60, help="drives per pin (the first from the pin itself)")
    m.add_argument("--seed", type=int, default=251)
    c = sub.add_parser("check", help="the model's first waypoint at every pin of the JSON")
    c.add_argument("pins")
    c.add_argument("--model", default="pignav-sim-apt0")
    c.add_argument("--show", type=int, nargs="+", default=[], help="episode indices that were shown")
    c.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    make(args) if args.cmd == "make" else check(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
