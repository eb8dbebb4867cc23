"""Session 18: does a checkpoint's escape at hand-over states depend on seeing the escape in its goal image?

Open loop, on the first frame of each recorded hand-over drive (where the robot had just been blocked) that
ended at its rollout's goal (fewer frames than the cap: the expert arrived), the model's 2nd waypoint against the
expert's, with two goals: a frame drawn from the next `--max-goal-frames` of the drive, as training draws them
(mostly a view a few steps into the escape), and the drive's last frame, the rollout's own goal (what the
benchmark gives the policy: the goal of the task, wherever it is).

    V5=$(bash models/pignav-sim-apt0/eval/version.sh 5)   # version 5, from git
    python models/pignav-sim-apt0/eval/goalimg/handover_goal_fit.py $V5 runs/crop_crop/last \
        runs/crop_nocrop/last --data data/camop_std_collide \
        --json models/pignav-sim-apt0/eval/goalimg/handover_goal_fit_v5.json
"""

import argparse

import numpy as np
import torch
from pignav_demo.diagnose import heading_errors_deg, print_json

from pignav_sdk import Policy
from pignav_sdk.train import NavDataset


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="+", help="checkpoints (names or directories)")
    ap.add_argument("--data", default="data/camop_std_collide")
    ap.add_argument("--max-frames", type=int, default=16, help="the drives' frame cap (`onpolicy --max-frames`)")
    ap.add_argument("--max-goal-frames", type=int, default=16)
    ap.add_argument("--split", default="all", choices=["all", "train", "val"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    out = {"data": args.data, "split": args.split}
    for name in args.models:
        policy = Policy.from_pretrained(name)
        ds = NavDataset([args.data], image_size=policy.image_size, preprocess=policy.config.preprocess,
                        split=args.split, progress=False, max_goal_frames=args.max_goal_frames)  # fmt: skip
        first = [i for i, (tr, t) in enumerate(ds.index) if t == ds.trajectories[tr].first_sample
                 and len(ds.trajectories[tr]) - ds.trajectories[tr].first_sample < args.max_frames]  # fmt: skip
        idx = np.array(first)
        rows = {"hand-over states (drives that reached the goal)": len(idx)}
        for part in ("goal drawn as in training", "the rollout's goal (last frame)"):
            if part.startswith("the rollout"):
                ds.max_goal_frames = 10**6  # pick_goal clips at the trajectory's end ...
                ds.pick_goal = lambda i, rng, ds=ds: (int(ds.index[i][0]), int(ds.index[i][1]),
                                                      len(ds.trajectories[int(ds.index[i][0])]) - 1)  # ... the end
            errs, ahead = [], []
            for chunk in np.array_split(idx, max(1, len(idx) // 128)):
                b = ds.batch(chunk, np.random.default_rng(1))
                with torch.no_grad():
                    wp = policy.model(b.obs, b.goal, None)["waypoints"]
                errs.append(heading_errors_deg(wp, b.targets["waypoints"]))
                ahead.append((b.targets["distance"] * policy.metric_waypoint_spacing).numpy())
            e, a = np.concatenate(errs), np.concatenate(ahead)
            rows[part] = {"heading_err_deg_median": round(float(np.median(e)), 1),
                          "within_45deg_share": round(float(np.mean(e < 45)), 3),
                          "goal_path_distance_m_median": round(float(np.median(a)), 2)}
        out[name] = rows
    print_json(out, args.json)


if __name__ == "__main__":
    main()
