"""Session 30: how well does a checkpoint tell the yaw between two views of one spot? For every turn of a
make_rotations.py dataset: observation = its first frame, goal = its last (the spot seen |delta| = 10-60 deg further
round); the relative-pose head's yaw against the true delta. Reported: median absolute error (deg), the share within
10 deg, the share with the right sign, beside predicting 0 (a model that cannot match) and the error's correlation.
Only the signed yaw is seen: the heads put (cos, sin) on the unit circle, so a model that knew the turn's size but not
its sign would still best predict (1, 0), no turn.

    python models/pignav-sim/eval/matching/yaw_error.py CKPT DATA OUT_JSON
"""

import json
import math
import sys
from pathlib import Path

import numpy as np

from pignav_sdk import Policy
from pignav_sdk.train.dataset import read_traj_data


def main(ckpt: str, data: str, out: str) -> None:
    policy = Policy.from_pretrained(ckpt, device="cpu")
    obs, goal, true = [], [], []
    for pkl in sorted(Path(data).glob("*/traj_data.pkl")):
        _, yaw = read_traj_data(pkl)
        frames = np.load(pkl.parent / "frames.npy", mmap_mode="r")
        obs.append(np.asarray(frames[0]))
        goal.append(np.asarray(frames[-1]))
        true.append(math.remainder(float(yaw[-1] - yaw[0]), 2 * math.pi))
    true = np.degrees(np.asarray(true))
    pred = []
    for s in range(0, len(obs), 64):
        o = policy.step_batch(np.stack(obs[s : s + 64]), np.stack(goal[s : s + 64]))
        pred.append(np.degrees(np.asarray(o.relative_pose)[:, 2]))
    pred = np.concatenate(pred)
    err = np.abs((pred - true + 180) % 360 - 180)
    result = {
        "checkpoint": ckpt, "data": data, "turns": len(true),
        "median_abs_error_deg": round(float(np.median(err)), 2),
        "within_10deg": round(float((err <= 10).mean()), 3),
        "right_sign": round(float((np.sign(pred) == np.sign(true)).mean()), 3),
        "corr_pred_true": round(float(np.corrcoef(pred, true)[0, 1]), 3) if pred.std() > 0 else None,
        "predict_zero_median_abs_error_deg": round(float(np.median(np.abs(true))), 2),
        "pred_std_deg": round(float(pred.std()), 2), "true_std_deg": round(float(true.std()), 2),
    }
    print(json.dumps(result, indent=1))
    Path(out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main(*sys.argv[1:4])
