"""Session 12: how well does a checkpoint fit the expert at the states it is handed over from (the first frame of
each drive of data/ctx_collide: the robot just blocked), against later frames of the same drives, and how much
do its outputs move when its real context is replaced by none? Open loop, on the training data itself.
Session 13's code: "no history" is black context frames (what `None` means since session 13; session 12's JSONs,
made with its code, call the same replacement "standing still", the observation repeated), and "as blocked" gives
the observation itself as every context frame (the robot did not move).

    V4=$(bash models/pignav-sim-apt0/eval/version.sh 4)   # version 4, from git
    python models/pignav-sim-apt0/eval/context/handover_fit.py runs/ctx1/last $V4 \
        --json models/pignav-sim-apt0/eval/context/handover_fit.json
"""

import argparse

import numpy as np
import torch
from pignav_demo.diagnose import heading_errors_deg, print_json

from pignav_sdk import Policy
from pignav_sdk.train import NavDataset


def heading_err(wp: torch.Tensor, tgt: torch.Tensor) -> float:
    """Median angle (degrees) between the directions of the 2nd waypoint of `wp` and of `tgt` (the lower of the two
    middle values, torch's median, which made the committed JSONs)."""
    e = np.sort(heading_errors_deg(wp, tgt))
    return float(e[(len(e) - 1) // 2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="+", help="checkpoints (names or directories)")
    ap.add_argument("--data", default="data/ctx_collide")
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--split", default="all", choices=["all", "train", "val"],
                    help="drives to sample (val: the 5 %% `pignav train` holds out by name, unseen in training)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    out = {}
    for name in args.models:
        policy = Policy.from_pretrained(name)
        K = policy.config.context_frames
        ds = NavDataset([args.data], image_size=policy.image_size, preprocess=policy.config.preprocess,
                        split=args.split, progress=False, context_frames=max(K, 2), max_goal_frames=16)  # fmt: skip
        first = np.array([i for i, (tr, t) in enumerate(ds.index) if t == ds.trajectories[tr].first_sample])
        later = np.array([i for i, (tr, t) in enumerate(ds.index) if t > ds.trajectories[tr].first_sample + 2])
        rows = {}
        for part, idx in (("hand-over frames", first), ("frames 3+ of the drives", later)):
            sel = np.random.default_rng(0).choice(idx, min(args.samples, len(idx)), replace=False)
            b = ds.batch(sel, np.random.default_rng(1))
            with torch.no_grad():
                real = policy.model(b.obs, b.goal, b.context[:, :K] if K else None)["waypoints"]
                static = policy.model(b.obs, b.goal, None)["waypoints"]
                blocked = (policy.model(b.obs, b.goal, b.obs[:, None].expand(-1, K, -1, -1, -1))["waypoints"]
                           if K else static)  # fmt: skip
            s, tgt = policy.metric_waypoint_spacing, b.targets["waypoints"]

            rows[part] = {
                "samples": len(sel),
                "heading_err_deg_median": round(heading_err(real, tgt), 2),
                "heading_err_deg_median_no_history": round(heading_err(static, tgt), 2),
                "heading_err_deg_median_as_blocked": round(heading_err(blocked, tgt), 2),
                "wp1_err_m_mean": round(float((real[:, 0, :2] - tgt[:, 0, :2]).norm(dim=-1).mean()) * s, 4),
                "context_moves_waypoints_m_mean": round(
                    float((real[:, :3, :2] - static[:, :3, :2]).norm(dim=-1).mean()) * s, 4),
            }  # fmt: skip
        if K:
            rows["context_embed_abs_weight_mean"] = float(policy.model.context_embed.proj.weight.detach().abs().mean())
            rows["patch_embed_abs_weight_mean"] = float(policy.model.patch_embed.proj.weight.detach().abs().mean())
            rows["motion_embed_out_abs_weight_mean"] = float(policy.model.motion_embed[2].weight.detach().abs().mean())
        out[name] = rows
    print_json(out, args.json)


if __name__ == "__main__":
    main()
