"""Session 32: the pair runs' open-loop checks side by side: per checkpoint tag, the yaw of unseen turns
(`yaw_TAG.json`) and steering agreement in scenes 1000, 1001 and 5 (`diagnose_TAG_sS.json`): median steering error
toward goals in view against "straight ahead", all pairs likewise, and how much waypoint 5's y varies with the goal.

    python models/pignav-sim/eval/pair/summarize.py pretext_init kept_epoch_001 pw_epoch_001 pw_epoch_002 pw_epoch_003
    python models/pignav-sim/eval/pair/summarize.py --dir models/pignav-sim/eval/dagger dag0 dag1   # session 33's
"""

import json
import sys
from pathlib import Path

HERE = Path(__file__).parent


def main() -> None:
    args = sys.argv[1:]
    here = HERE
    if args[:1] == ["--dir"]:
        here, args = Path(args[1]), args[2:]
    print("| checkpoint | yaw error deg (no turn) / right sign | scene: in-view steering err (straight) | all pairs "
          "err (straight) | wp5 y varies with goal, m |")
    print("|---|---|---|---|---|")
    for tag in args:
        y = json.loads((here / f"yaw_{tag}.json").read_text())
        yaw = f"{y['median_abs_error_deg']:.1f} ({y['predict_zero_median_abs_error_deg']:.1f}) / {y['right_sign']:.2f}"
        view, full, vary = [], [], []
        for s in (1000, 1001, 5):
            path = here / f"diagnose_{tag}_s{s}.json"
            if not path.exists():
                continue
            d = json.loads(path.read_text())
            st = d["steering"]
            straight = st["in_view_straight_ahead_median_error_deg"]
            view.append(f"{s}: {st['in_view_median_error_deg']:.1f} ({straight:.1f})")
            full.append(f"{st['median_error_deg']:.1f} ({st['straight_ahead_median_error_deg']:.1f})")
            vary.append(f"{d['goal_varies']['waypoint5_y_m']:.3f}")
        print(f"| {tag} | {yaw} | {'; '.join(view)} | {'; '.join(full)} | {' / '.join(vary)} |")


if __name__ == "__main__":
    main()
