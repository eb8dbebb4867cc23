"""Print the insights table (markdown) from the runs of docs/insights/run.sh: python docs/insights/table.py DIR."""

import json
import sys
from pathlib import Path

RUNS = [("early_all", "early", "all four"), ("late_all", "late", "all four"),
        ("early_waypoints", "early", "waypoints only")]


def main(root: str) -> None:
    print("| run | fusion | heads | steps | train min | val_waypoints | val wp1 err (m) | steering within 30 deg | "
          "steering median err (deg) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, fusion, heads in RUNS:
        d = Path(root) / name
        if not (d / "log.jsonl").exists():
            print(f"| {name} | {fusion} | {heads} | not run | | | | | |")
            continue
        rows = [json.loads(line) for line in (d / "log.jsonl").read_text().splitlines() if line.strip()]
        val = [r for r in rows if "val_waypoints" in r][-1]
        diag = json.loads((d / "diagnose.json").read_text())["steering"]
        print(f"| {name} | {fusion} | {heads} | {val['step']} | {val['wall_time_s'] / 60:.1f} | "
              f"{val['val_waypoints']:.2f} | {val['val_wp1_err_m']:.3f} | {diag['within_30deg']:.2f} | "
              f"{diag['median_error_deg']:.0f} |")
    print(f"\n(straight ahead on the same pairs: within 30 deg {diag['straight_ahead_within_30deg']:.2f}, "
          f"median error {diag['straight_ahead_median_error_deg']:.0f} deg)")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/insights")
