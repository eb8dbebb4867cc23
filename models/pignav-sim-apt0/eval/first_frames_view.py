"""A view of a dataset whose samples are only each drive's first frame(s) (after its context prefix): a folder of
symlinks to SRC's trajectories with a `dataset.json` whose rows say `"sample_frames": 1` (the drive's other frames
stay waypoint, goal and path targets; `pignav_sdk.train.dataset`). Repeating `--data DST` then weights the states
the drives start from: the hand-over states of `pignav-demo onpolicy`, the contact states of `datagen
--contact-prob`. `--blocked-tries N` also shows them as after N more blocked moves at the same pose. `--sample-frames
N` keeps each drive's first N frames as observations; `--goal-end` makes every sample's goal the drive's last frame
(`"goal": "end"`; of its segment, where the dataset splits a drive at a jump): session 32's far turn pairs, a turn's
first three frames against its last.

    python models/pignav-sim-apt0/eval/first_frames_view.py data/contact_cl data/contact_cl_first
    python models/pignav-sim-apt0/eval/first_frames_view.py data/rot20 data/rot20_far --sample-frames 3 --goal-end

Does nothing (and says so) if DST/dataset.json exists.
"""

import argparse
import json
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("src", type=Path, help="dataset folder (with dataset.json)")
    ap.add_argument("dst", type=Path, help="the view to write (created)")
    ap.add_argument("--blocked-tries", type=int, default=0, metavar="N")
    ap.add_argument("--sample-frames", type=int, default=1, metavar="N", help="observation frames per drive")
    ap.add_argument("--goal-end", action="store_true", help="every goal is the drive's last frame")
    args = ap.parse_args()
    if (args.dst / "dataset.json").exists():
        print(f"{args.dst}/dataset.json exists: left as it is (delete the folder to write the view again)")
        return
    meta = json.loads((args.src / "dataset.json").read_text())
    args.dst.mkdir(parents=True, exist_ok=True)
    for r in meta["trajectories"]:
        link = args.dst / r["name"]
        if not link.exists():
            link.symlink_to((args.src / r["name"]).resolve())
        r["sample_frames"] = args.sample_frames
        if args.goal_end:
            r["goal"] = "end"
        if args.blocked_tries:
            r["blocked_tries"] = args.blocked_tries
    (args.dst / "dataset.json").write_text(json.dumps(meta, indent=1))


if __name__ == "__main__":
    main()
