"""Session 44: how each distance head ranks the nearby places of other drives, per view, as a map places the robot.

On the held-out drives of `run_cross_val.sh` (data/val_apt0_cross and its pairs.json, frames no model trained on),
each of --views (300) views with at least 4 partners in other drives is read against all its partners, forward (the
view as observation) and backward (swapped), by every model: the same views and partners for all. Printed and
written to ranking.json, per model and reading (forward, backward, their mean as the map reads both ways): the share
of views whose predicted nearest partner is more than 1 m (along the path) farther than the truly nearest one
("misplaced"), and the mean per-view Spearman rank correlation with the true path lengths; and, per model, how often
its forward and backward readings misplace the *same* views (the mean gains most when they do not). Then the mean of
one model's forward reading and another's backward one, as a map that asked two heads would read.

    python models/pignav-sim-apt0/eval/ftv4/cross_val/ranking.py [--views 300]
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import torch

from pignav_sdk import Policy
from pignav_sdk.checkpoint import resolve
from pignav_sdk.preprocess import preprocess_images
from pignav_sdk.train.dataset import NavDataset
from pignav_sdk.units import distance_to_metric

MODELS = {"v6": "pignav-sim-apt0", "ftv4op5n": "runs/ftv4op5n/last", "ftv4op5b3": "runs/ftv4op5b3/last",
          "ftv4op5b3x": "runs/ftv4op5b3x/last", "ftv4op5b3x2": "runs/ftv4op5b3x2/last",
          "ftv4op5b3x3": "runs/ftv4op5b3x3/last"}  # fmt: skip
DATA = "data/val_apt0_cross"
MARGIN_M = 1.0


def ranks(x: np.ndarray) -> np.ndarray:
    r = np.empty(len(x))
    r[np.argsort(x, kind="stable")] = np.arange(len(x))
    return r


def read(policy: Policy, ds: NavDataset, pairs: list[tuple[int, int]], backward: bool) -> np.ndarray:
    """The head's metres for (observation frame, goal frame) pairs, images swapped if `backward`."""
    out = []
    for s in range(0, len(pairs), 128):
        chunk = np.array(pairs[s : s + 128])
        o, g = (chunk[:, 1], chunk[:, 0]) if backward else (chunk[:, 0], chunk[:, 1])
        obs, _ = preprocess_images(np.asarray(ds.frames[o]), ds.image_size, ds.preprocess)
        goal, _ = preprocess_images(np.asarray(ds.frames[g]), ds.image_size, ds.preprocess)
        with torch.no_grad():
            d = policy.predict_normalized(obs.to(policy.device), goal.to(policy.device))["distance"].cpu().numpy()
        out.append(distance_to_metric(d, policy.metric_waypoint_spacing))
    return np.concatenate(out)


def scores(views: list[np.ndarray], truth: list[np.ndarray]) -> tuple[np.ndarray, float]:
    """(per view: misplaced?, mean per-view Spearman) for readings `views` against `truth`."""
    bad = np.array([t[np.argmin(v)] > t.min() + MARGIN_M for v, t in zip(views, truth, strict=True)])
    rho = [np.corrcoef(ranks(v), ranks(t))[0, 1] for v, t in zip(views, truth, strict=True)]
    return bad, float(np.nanmean(rho))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--views", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(Path(__file__).with_name("ranking.json")))
    args = p.parse_args()
    first = Policy.from_pretrained(resolve(MODELS["v6"]))
    ds = NavDataset([DATA], image_size=first.image_size, preprocess=first.config.preprocess, split="all",
                    progress=False, cross_prob=1.0)  # fmt: skip
    count = np.diff(ds.cross_start)
    rng = np.random.default_rng(args.seed)
    chosen = rng.choice(np.flatnonzero(count >= 4), size=args.views, replace=False)
    groups = [np.arange(ds.cross_start[f], ds.cross_start[f + 1]) for f in chosen]
    pairs = [(int(f), int(ds.cross_goal[k])) for f, g in zip(chosen, groups, strict=True) for k in g]
    truth = [ds.cross_metres[g] for g in groups]
    cuts = np.cumsum([len(g) for g in groups])[:-1]
    readings = {}
    for tag, path in MODELS.items():
        if tag != "v6" and not Path(path).exists():
            print(f"skip {tag}: {path} not here")
            continue
        policy = first if tag == "v6" else Policy.from_pretrained(resolve(path))
        if (policy.image_size, policy.config.preprocess) != (first.image_size, first.config.preprocess) or \
                policy.config.context_frames:
            raise SystemExit(f"{tag}: another input size or context frames; this script reads as version 6 does")
        readings[tag] = {d: np.split(read(policy, ds, pairs, d == "backward"), cuts) for d in ("forward", "backward")}
        print(f"read {tag}")
    out = {"data": DATA, "views": args.views, "pairs": len(pairs), "misplaced_margin_m": MARGIN_M, "models": {},
           "mixed_forward_backward": {}}  # fmt: skip
    for tag, r in readings.items():
        mean = [(a + b) / 2 for a, b in zip(r["forward"], r["backward"], strict=True)]
        row = {}
        bad = {}
        for name, views in (("forward", r["forward"]), ("backward", r["backward"]), ("mean", mean)):
            bad[name], rho = scores(views, truth)
            row[name] = {"misplaced": round(float(bad[name].mean()), 4), "spearman": round(rho, 4)}
        row["misplaced_by_both_readings"] = round(float((bad["forward"] & bad["backward"]).mean()), 4)
        out["models"][tag] = row
        print(tag, row)
    for a, b in itertools.permutations(readings, 2):
        mean = [(x + y) / 2 for x, y in zip(readings[a]["forward"], readings[b]["backward"], strict=True)]
        bad, rho = scores(mean, truth)
        out["mixed_forward_backward"][f"{a} forward + {b} backward"] = {"misplaced": round(float(bad.mean()), 4),
                                                                       "spearman": round(rho, 4)}  # fmt: skip
    for k, v in sorted(out["mixed_forward_backward"].items(), key=lambda kv: kv[1]["misplaced"])[:8]:
        print(k, v)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
