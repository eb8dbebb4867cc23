"""Session 18: does the policy know how to leave a wall when its goal image shows the way out?

At every *pinned* step (a move blocked at once) of the first N benchmark episodes, the policy's first waypoint is
compared with the benchmark expert's move from the same pose, three ways: with the episode's goal image (what the
benchmark gives it, as `diagnose --pinned`), and with a goal image rendered on the expert's shortest path 1 m and
2 m ahead (what the hand-over samples of training show it: their goals are frames of the expert's drive out of the
same state, at most `max_goal_frames` ahead). If the escape is much better with the near goal, the model has
learned the escape only from goal images that show it, and hand-over samples need the episode's real goal.

    V5=$(bash models/pignav-sim-apt0/eval/version.sh 5)   # version 5, from git
    python models/pignav-sim-apt0/eval/goalimg/pinned_goal_probe.py --model $V5 --episodes 25 \
        --ahead 0.5 1 2 --json models/pignav-sim-apt0/eval/goalimg/pinned_goal_probe_v5_s0.json
"""

import argparse
import json
import math

import numpy as np
from pignav_demo.benchmark import EpisodeRunner, load_policy, sample_episodes, waypoints_from
from pignav_demo.diagnose import angle_diff_deg, pose_along, world_for
from pignav_demo.expert import Expert, Planner, PlanningError, world_to_robot
from pignav_demo.robot import CameraConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="pignav-sim-apt0")
    ap.add_argument("--scene", type=int, default=0)
    ap.add_argument("--level", default="easy")
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ahead", type=float, nargs="+", default=[1.0, 2.0], help="metres along the expert's path")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    policy = load_policy(args.model)
    world = world_for(args.scene, policy, CameraConfig().image_size)  # rendered as `pignav-demo eval` does
    rows = []
    try:
        planner = Planner(world.grid)
        expert = Expert(planner, spacing=0.25, n_waypoints=1)
        runner = EpisodeRunner(world, policy, planner=planner)
        for ep in sample_episodes(planner, args.scene, args.level, args.episodes, args.seed):
            runner.reset(ep)
            while not runner.done:
                pose = world.pose
                obs = world.render()
                info = runner.step(obs)
                if not (info["collided"] and info["moved"] < 0.01):
                    continue
                try:
                    exp = world_to_robot(pose, expert.waypoints_world(pose, ep.goal[:2], n=1))[0]
                    path = planner.shortest_path(pose[:2], ep.goal[:2])
                except PlanningError:
                    continue
                row = {"episode": ep.index, "expert": math.degrees(math.atan2(exp[1], exp[0])),
                       "real": math.degrees(math.atan2(*waypoints_from(info["output"])[0][1::-1]))}
                for a in args.ahead:
                    goal = world.render_goal(tuple(pose_along(path, a)))
                    wp = waypoints_from(policy.step(obs, goal))[0]
                    row[f"ahead_{a:g}m"] = math.degrees(math.atan2(wp[1], wp[0]))
                world.set_pose(pose, check=False)
                rows.append(row)
    finally:
        world.close()
    keys = ["real"] + [f"ahead_{a:g}m" for a in args.ahead]
    exp = np.array([r["expert"] for r in rows])
    out = {"model": args.model, "scene": args.scene, "level": args.level, "episodes": args.episodes,
           "pinned_steps": len(rows), "episodes_with_pinned_steps": len({r["episode"] for r in rows}),
           "goal_image": {}}
    for k in keys:
        pol = np.array([r[k] for r in rows])
        out["goal_image"][k] = {
            "angle_policy_to_expert_deg_median": round(float(np.median(angle_diff_deg(pol, exp))), 1),
            "within_45deg_of_expert_share": round(float(np.mean(angle_diff_deg(pol, exp) < 45)), 3),
            "policy_move_deg_median_abs": round(float(np.median(np.abs(pol))), 1),
        }
    out["expert_move_deg_median_abs"] = round(float(np.median(np.abs(exp))), 1)
    print(json.dumps(out, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
