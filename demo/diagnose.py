"""Does a checkpoint look at its goal image? An open-loop check in one scene.

    python -m pignav_demo.diagnose --model pignav-sim-apt0 --scene 0

Renders N random free poses, then scores (a) one observation against the N goal images and (b) the N
observations against one goal, each in a single ``step_batch`` call, and prints how much each output varies
(standard deviation over the batch). A policy that steers toward its goal must vary its *lateral* outputs with
the goal; one that learned only the average action ("straight ahead") varies the distance but not the sides.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def goal_sensitivity(policy, scene: int = 0, n: int = 24, seed: int = 0, image_size: int = 96) -> dict:
    """Standard deviations of the outputs when only the goal varies, and when only the observation varies."""
    from .expert import Planner
    from .robot import World

    rng = np.random.default_rng(seed)
    with World(scene, image_size=image_size) as world:
        planner = Planner(world.grid)
        poses = []
        while len(poses) < n:
            xy = planner.sample_free(rng)
            poses.append((float(xy[0]), float(xy[1]), float(rng.uniform(-np.pi, np.pi))))
        obs = [world.render(p) for p in poses]
        goals = [world.render_goal(p) for p in poses]

    def stats(out) -> dict:
        return {"relative_pose_x_m": float(out.relative_pose[:, 0].std()),
                "relative_pose_y_m": float(out.relative_pose[:, 1].std()),
                "waypoint5_y_m": float(out.waypoints[:, 4, 1].std()),
                "distance_m": float(np.std(out.distance))}

    return {"scene": scene, "n": n, "seed": seed,
            "goal_varies": stats(policy.step_batch(obs[0], goals)),
            "obs_varies": stats(policy.step_batch(obs, goals[0]))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="pignav-sim-apt0", help="bundled checkpoint name or directory")
    ap.add_argument("--scene", type=int, default=0, help="scene seed (default 0)")
    ap.add_argument("--n", type=int, default=24, help="number of random poses (default 24)")
    ap.add_argument("--seed", type=int, default=0, help="pose sampling seed (default 0)")
    args = ap.parse_args(argv)
    from pignav_sdk import Policy

    res = goal_sensitivity(Policy.from_pretrained(args.model), args.scene, args.n, args.seed)
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
