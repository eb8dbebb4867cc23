"""Session 42 (a diagnostic, not a product command): give checkpoint CKPT a distance calibration that maps its
readings onto a reference checkpoint's readings of the same true distances, so map and navigator thresholds tuned
with the reference (the bundled pignav-sim-apt0) mean for CKPT what they mean for it.

Both calibrations come from `pignav calibrate ... --json` reports fitted on the same pairs (same data, split,
direction, seed): CKPT's reading d -> true t = cal_ckpt(d) -> the reference's reading of t = cal_ref.inverse(t).

    python models/pignav-sim-apt0/eval/calibration/onto_reference.py CKPT CKPT_REPORT.json REF_REPORT.json OUT
"""

import json
import sys
from pathlib import Path

import numpy as np

from pignav_sdk.calibration import DistanceCalibration
from pignav_sdk.train.calibrate import write_calibrated


def main(ckpt: str, ckpt_report: str, ref_report: str, out: str) -> None:
    mine = DistanceCalibration.from_dict(json.loads(Path(ckpt_report).read_text())["calibration"])
    ref = DistanceCalibration.from_dict(json.loads(Path(ref_report).read_text())["calibration"])
    pred = np.asarray(mine.predicted)
    onto = ref.inverse(mine(pred)).astype(np.float64)
    onto = np.maximum.accumulate(onto)  # monotone (flat stretches of either curve)
    fit = {"onto_reference": {"ckpt_report": ckpt_report, "reference_report": ref_report}}
    cal = DistanceCalibration(tuple(pred), tuple(onto), fit)
    write_calibrated(Path(ckpt), Path(out), cal)
    print("knots (CKPT's m -> reference's m):", ", ".join(f"{a:.2f}->{b:.2f}" for a, b in zip(pred, onto, strict=True)))


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    main(*sys.argv[1:])
