"""Session 30: a non-learned reference for yaw_error.py: the horizontal shift that best aligns the two views (mean
absolute difference of the overlapping columns of grey 64 px images, shifts of -40..40 px), turned into degrees
through the pinhole model of the 120 deg camera. If this finds the turn, the frames carry it and a model that does
not has failed to learn it.

    python models/pignav-sim/eval/matching/shift_baseline.py DATA OUT_JSON
"""

import json
import math
import sys
from pathlib import Path

import cv2
import numpy as np

from pignav_sdk.train.dataset import read_traj_data

HFOV = math.radians(120.0)
S = 64


def best_shift(a: np.ndarray, b: np.ndarray, max_shift: int = 40) -> int:
    """Column shift s minimising the mean |a[:, x] - b[:, x - s]| over the overlap (positive: b's content is s px
    further right in a)."""
    errs = {}
    for s in range(-max_shift, max_shift + 1):
        if s >= 0:
            errs[s] = np.abs(a[:, s:] - b[:, : S - s]).mean()
        else:
            errs[s] = np.abs(a[:, : S + s] - b[:, -s:]).mean()
    return min(errs, key=errs.get)


def main(data: str, out: str) -> None:
    f = (S / 2) / math.tan(HFOV / 2)  # focal length in pixels
    err, true, pred = [], [], []
    for pkl in sorted(Path(data).glob("*/traj_data.pkl")):
        _, yaw = read_traj_data(pkl)
        frames = np.load(pkl.parent / "frames.npy", mmap_mode="r")
        grey = [cv2.cvtColor(cv2.resize(np.asarray(frames[i]), (S, S), interpolation=cv2.INTER_AREA),
                             cv2.COLOR_RGB2GRAY).astype(np.float32) for i in (0, -1)]  # fmt: skip
        s = best_shift(grey[0], grey[1])
        # a turn to the left (yaw +) moves what the first view saw to the right in the second: goal = obs shifted
        # by -s; the column at the image centre moves from x = 0 to x = f tan(delta)
        d = math.degrees(math.atan(-s / f))
        t = math.degrees(math.remainder(float(yaw[-1] - yaw[0]), 2 * math.pi))
        true.append(t), pred.append(d), err.append(abs(d - t))
    err, true, pred = np.array(err), np.array(true), np.array(pred)
    result = {"data": data, "turns": len(err), "median_abs_error_deg": round(float(np.median(err)), 2),
              "within_10deg": round(float((err <= 10).mean()), 3),
              "right_sign": round(float((np.sign(pred) == np.sign(true)).mean()), 3),
              "predict_zero_median_abs_error_deg": round(float(np.median(np.abs(true))), 2)}
    print(json.dumps(result, indent=1))
    Path(out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main(*sys.argv[1:3])
