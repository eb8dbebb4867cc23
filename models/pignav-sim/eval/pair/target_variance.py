"""Session 32: how the pose loss's four components share the targets' variance, per dataset. For 3000 random samples
of each folder (goals drawn as the trainer draws them, up to --max-goal-frames ahead, or the segment's last frame for
rows with "goal": "end"), the variance across samples of x, y (spacings) and cos, sin of the relative pose's targets
and of each waypoint's (averaged over the 10). A model that predicts each component's mean scores that variance; the
components with little of it count for little in D = dx^2 + dy^2 + dcos^2 + dsin^2, whatever they mean for steering.

    python models/pignav-sim/eval/pair/target_variance.py data/zs_inview data/zs_expert data/rot20 data/rot20_far \
        --json models/pignav-sim/eval/pair/target_variance.json
"""

import argparse
import json

import numpy as np

from pignav_sdk.train.dataset import load_trajectories, parse_root, sample_targets

COMPONENTS = ("x", "y", "cos", "sin")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data", nargs="+", help="GNM-layout dataset folders")
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--max-goal-frames", type=int, default=16)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    out = {}
    for root in args.data:
        path, spacing = parse_root(root)
        trajs = load_trajectories(path, spacing)
        rng = np.random.default_rng(0)
        rows = {"waypoints": [], "relative_pose": []}
        obs = [(i, t) for i, tr in enumerate(trajs)
               for t in range(tr.first_sample, len(tr) if tr.end_sample is None else tr.end_sample)]  # fmt: skip
        for k in rng.integers(len(obs), size=args.samples):
            i, t = obs[int(k)]
            tr = trajs[i]
            g = len(tr) - 1 if tr.goal_at_end else int(rng.integers(t, min(t + args.max_goal_frames, len(tr) - 1) + 1))
            s = sample_targets(tr, t, g)
            for key in rows:
                rows[key].append(s[key])
        out[root] = {}
        for key, v in rows.items():
            var = np.asarray(v).var(0).reshape(-1, 4).mean(0)  # across samples, per waypoint, then their mean
            out[root][key] = {c: round(float(x), 4) for c, x in zip(COMPONENTS, var, strict=True)}
            print(f"{root:20s} {key:14s} variance " + "  ".join(f"{c} {x:.3f}" for c, x in zip(COMPONENTS, var,
                                                                                                  strict=True)))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"samples": args.samples, "max_goal_frames": args.max_goal_frames, "variance": out}, f, indent=1)


if __name__ == "__main__":
    main()
