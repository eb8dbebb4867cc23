"""Session 25: at the policy's pins, is the expert's label one direction or several?

A regression head trained with a squared loss predicts the mean of the labels it cannot tell apart. If, around a
pose where the policy pins itself, the clearance-keeping expert (the labeller of the training data) sends the robot
one way from some poses and another way from nearby ones (left past a door jamb, or back off it), the mean of those
labels can point into the obstacle even though no single label does. This probe runs the policy alone on the first
N benchmark episodes, keeps each distinct pinned pose (a move blocked within its first centimetre), and draws K
poses around it (within --radius metres and --yaw degrees, collision-free); for each it asks the expert for its
first two waypoints (0.5 m) toward the episode's goal, in the perturbed pose's own frame. Per pin it reports how
spread the directions are (mean resultant length R: 1 = all the same), the share more than 60 degrees from their
circular mean, and whether a move along the *mean* label from the pin is blocked at once, beside the policy's move.

    python models/pignav-sim-apt0/eval/modes/label_modes.py --model pignav-sim-apt0 --episodes 25 \
        --json models/pignav-sim-apt0/eval/modes/label_modes_v6_s0.json
"""

import argparse
import json
import math

import numpy as np
from pignav_demo.benchmark import EpisodeRunner, load_policy, sample_episodes, waypoints_from
from pignav_demo.diagnose import world_for
from pignav_demo.expert import Expert, Planner, world_to_robot
from pignav_demo.robot import wrap_angle


def blocked_at_once(world, pose, direction_rad: float) -> bool:
    """Would a move from `pose` along `direction_rad` (robot frame) stop within its first centimetre (the first
    point `World.move_to` checks)?"""
    x, y, yaw = pose
    a = yaw + direction_rad
    first = world.grid.clearance_at(np.array([x + 0.01 * math.cos(a)]), np.array([y + 0.01 * math.sin(a)]))
    return bool(first[0] <= world.robot_radius)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="pignav-sim-apt0")
    ap.add_argument("--level", default="easy")
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--samples", type=int, default=64, help="perturbed poses per pin (K)")
    ap.add_argument("--radius", type=float, default=0.10, help="metres of position perturbation")
    ap.add_argument("--yaw", type=float, default=10.0, help="degrees of heading perturbation")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    policy = load_policy(args.model)
    world = world_for(0, policy, 96)
    rng = np.random.default_rng(args.seed)
    pins = []
    try:
        planner = Planner(world.grid)
        labeller = Expert(Planner(world.grid, clearance_weight=3.0, preferred_clearance=0.3), spacing=0.25,
                          n_waypoints=2)
        runner = EpisodeRunner(world, policy, planner=planner)
        for ep in sample_episodes(planner, 0, args.level, args.episodes, 0):
            runner.reset(ep)
            seen = set()
            while not runner.done:
                pose = world.pose
                info = runner.step()
                key = tuple(np.round(pose, 3))
                if not (info["collided"] and info["moved"] < 0.01) or key in seen:
                    continue
                seen.add(key)
                wp = waypoints_from(info["output"])[0]
                dirs = []
                while len(dirs) < args.samples:
                    r, t = args.radius * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
                    p = np.array([pose[0] + r * math.cos(t), pose[1] + r * math.sin(t),
                                  pose[2] + math.radians(rng.uniform(-args.yaw, args.yaw))])
                    if world.grid.clearance_at(np.array([p[0]]), np.array([p[1]]))[0] <= world.robot_radius:
                        continue
                    w = world_to_robot(p, labeller.waypoints_world(p, ep.goal[:2], n=2))[1]
                    dirs.append(math.atan2(w[1], w[0]))
                d = np.asarray(dirs)
                c, s = np.cos(d).mean(), np.sin(d).mean()
                mean_dir = math.atan2(s, c)
                off = np.abs(wrap_angle(d - mean_dir))
                pol_dir = math.atan2(wp[1], wp[0])
                own = world_to_robot(pose, labeller.waypoints_world(pose, ep.goal[:2], n=2))[1]
                pins.append({"episode": ep.index, "pose": [round(float(v), 4) for v in pose],
                             "R": round(float(math.hypot(c, s)), 3),
                             "share_over_60deg_from_mean": round(float(np.mean(off > math.radians(60))), 3),
                             "mean_label_deg": round(math.degrees(mean_dir), 1),
                             "mean_label_blocked": blocked_at_once(world, pose, mean_dir),
                             "own_label_deg": round(math.degrees(math.atan2(own[1], own[0])), 1),
                             "own_label_blocked": blocked_at_once(world, pose, math.atan2(own[1], own[0])),
                             "policy_deg": round(math.degrees(pol_dir), 1),
                             "policy_blocked": blocked_at_once(world, pose, pol_dir)})
    finally:
        world.close()
    R = np.array([p["R"] for p in pins])
    out = {"model": args.model, "level": args.level, "episodes": args.episodes, "samples": args.samples,
           "radius_m": args.radius, "yaw_deg": args.yaw, "pins": len(pins),
           "R_median": float(np.median(R)) if pins else None,
           "pins_with_R_below_0.7": int(np.sum(R < 0.7)),
           "pins_mean_label_blocked": int(sum(p["mean_label_blocked"] for p in pins)),
           "pins_own_label_blocked": int(sum(p["own_label_blocked"] for p in pins)),
           "pins_policy_blocked": int(sum(p["policy_blocked"] for p in pins)),
           "per_pin": pins}
    print(json.dumps({k: v for k, v in out.items() if k != "per_pin"}, indent=1))
    for p in pins:
        print(p)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
