"""Session 13: what the expert does at the hand-over states of data/ctx_collide (the robot just blocked), and how
far the robot had moved in the step before (its first context frame to the hand-over frame).

    python models/pignav-sim-apt0/eval/context/handover_labels.py \
        --json models/pignav-sim-apt0/eval/context/handover_labels.json
"""

import argparse
import json
import pickle
from pathlib import Path

import numpy as np
from pignav_demo.diagnose import print_json


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="data/ctx_collide")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    root = Path(args.data)
    rows = json.loads((root / "dataset.json").read_text())["trajectories"]
    angle, step, moved = [], [], []
    for r in rows:
        with open(root / r["name"] / "traj_data.pkl", "rb") as f:
            d = pickle.load(f)
        pos, yaw, k = np.asarray(d["position"], float), np.asarray(d["yaw"], float).ravel(), r.get("context_prefix", 0)
        if k < 1 or len(pos) < k + 2:
            continue
        v = pos[k + 1] - pos[k]  # the expert's first step from the hand-over pose, in the robot's frame
        c, s = np.cos(-yaw[k]), np.sin(-yaw[k])
        angle.append(np.degrees(np.arctan2(s * v[0] + c * v[1], c * v[0] - s * v[1])))
        step.append(float(np.hypot(*v)))
        moved.append(float(np.hypot(*(pos[k] - pos[k - 1]))))
    angle, moved = np.abs(np.array(angle)), np.array(moved)
    pct = [10, 25, 50, 75, 90]
    out = {
        "drives": len(angle),
        "expert_first_step_off_heading_deg_p10_p25_p50_p75_p90": np.percentile(angle, pct).round(1).tolist(),
        "expert_first_step_backward_share": round(float((angle > 90).mean()), 3),
        "expert_first_step_m_median": round(float(np.median(step)), 3),
        "robot_moved_in_the_blocked_step_m_p10_p25_p50_p75_p90": np.percentile(moved, pct).round(3).tolist(),
        "robot_did_not_move_share": round(float((moved < 0.01).mean()), 3),
    }  # fmt: skip
    print_json(out, args.json)


if __name__ == "__main__":
    main()
