"""`pignav calibrate`: fit a checkpoint's distance calibration on trajectories it has not trained on.

The checkpoint's frames go through its own preprocessing; each pair is an observation and a goal up to
``max_goal_frames`` ahead on the same trajectory, whose true distance is the path length between them (the
distance head's training target, in metres). With ``cross=True`` the pairs are instead the folders' ``pairs.json``
rows (`pignav_sdk.train.dataset.read_pairs`): frames of *other* drives near the observation, as a topological map
compares a view with places recorded on other passes. The fitted `DistanceCalibration` goes into a copy of the
checkpoint (weights unchanged, byte for byte); `Policy` applies it to every distance it predicts
(`pignav_sdk.calibration`).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from ..calibration import (
    DistanceCalibration,
    compose_onto_reference,
    distance_errors,
    fit_distance_calibration,
)
from ..checkpoint import read_config, resolve
from ..errors import ConfigError, InvalidInputError
from ..units import distance_to_metric
from .dataset import PAIRS_FILE, NavDataset

#: Which way the pairs are read (`distance_pairs`' `direction`).
DIRECTIONS = ("forward", "backward", "both")


def distance_pairs(
    policy, data: list[str], *, samples: int = 4000, split: str = "val", val_fraction: float = 0.05,
    max_goal_frames: int = 40, batch_size: int = 128, seed: int = 0, progress: bool = True,
    direction: str = "forward", cross: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """(the head's metres, the true path metres) for `samples` observation / goal pairs of `data`'s `split`.

    `direction`: ``"forward"`` reads each pair as the training data shows it (the goal ahead on the drive);
    ``"backward"`` swaps the two images (the goal is where the robot came from, as a map scores a place from one
    seen later); ``"both"``: the mean of the two readings, the way topological maps and the navigator score a
    place (`pignav_sdk.topomap`). `cross`: the observation's partner from another drive (the folders'
    ``pairs.json``) as the goal, its path length the truth; observations without one are not drawn. The head's
    reading is raw: the policy's current calibration is not applied."""
    if "distance" not in policy.config.heads:
        raise ConfigError("this checkpoint has no distance head (heads.distance off): there is nothing to calibrate")
    if direction not in DIRECTIONS:
        raise ConfigError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    if direction != "forward" and policy.config.context_frames:
        raise ConfigError(
            f"direction {direction!r} swaps observation and goal, and this checkpoint takes "
            f"{policy.config.context_frames} context frames of the observation, which a goal frame has none of; "
            "use direction 'forward'"
        )
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"samples must be a positive integer, got {samples!r}")
    try:
        ds = NavDataset(data, image_size=policy.image_size, preprocess=policy.config.preprocess,
                        num_waypoints=policy.config.num_waypoints, max_goal_frames=max_goal_frames, split=split,
                        val_fraction=val_fraction, progress=progress, context_frames=policy.config.context_frames,
                        cross_prob=1.0 if cross else 0.0)  # fmt: skip
    except InvalidInputError as exc:
        if split == "val" and "no trajectories" in str(exc):
            raise InvalidInputError(f"{exc}; for data the checkpoint never trained on, use --split all") from None
        raise
    rng = np.random.default_rng(seed)
    eligible = np.arange(len(ds))
    if cross:  # observations with a partner in another drive loaded here (both in this split)
        frames = ds.offsets[ds.index[:, 0]] + ds.index[:, 1]
        eligible = np.flatnonzero(np.diff(ds.cross_start)[frames] > 0)
        if not len(eligible):
            raise InvalidInputError(f"no pairs of the {PAIRS_FILE} files of {list(map(str, data))} have both frames "
                                    f"in the {split!r} split; for data the checkpoint never trained on, use "
                                    "--split all")  # fmt: skip
    index = eligible[rng.choice(len(eligible), size=samples, replace=len(eligible) < samples)]
    pred, true = [], []
    bar = tqdm(total=samples, desc="calibrating", unit="pair", disable=not progress, file=sys.stderr)
    spacing = policy.metric_waypoint_spacing
    for start in range(0, samples, batch_size):
        batch = ds.batch(index[start : start + batch_size], rng, augment=False)
        obs, goal = batch.obs.to(policy.device), batch.goal.to(policy.device)
        readings = []
        if direction in ("forward", "both"):
            context = None if batch.context is None else batch.context.to(policy.device)
            readings.append(distance_to_metric(policy.predict_normalized(obs, goal, context)["distance"].cpu().numpy(),
                                               spacing))  # fmt: skip
        if direction in ("backward", "both"):
            readings.append(distance_to_metric(policy.predict_normalized(goal, obs)["distance"].cpu().numpy(), spacing))
        pred.append(np.mean(readings, axis=0))
        true.append((batch.targets["distance"] * batch.spacing).numpy())
        bar.update(len(batch.obs))
    bar.close()
    return np.concatenate(pred).astype(np.float64), np.concatenate(true).astype(np.float64)


def calibrate(
    policy, data: list[str], *, samples: int = 4000, knots: int = 12, split: str = "val", val_fraction: float = 0.05,
    max_goal_frames: int = 40, seed: int = 0, progress: bool = True, direction: str = "forward",
    reference=None, reference_name: str | None = None, cross: bool = False,
) -> CalibrationResult:
    """Fit `policy`'s distance calibration on `data`: the calibration, a report (errors per true-distance bin:
    the raw head, the calibration on the pairs it was fitted on, and a calibration fitted on half the pairs
    measured on the other half, the honest estimate) and the pairs themselves.

    `reference`: another `Policy` (with a distance head). The calibration then maps this head's reading onto the
    distance `reference` reports for the same true distance (through its own calibration, if it carries one), not
    onto the truth, so thresholds tuned with the reference mean the same for this checkpoint; the report's errors
    are against the reference's readings of the same pairs. `reference_name` is recorded in the fit. `cross`: the
    pairs of the folders' ``pairs.json`` (frames of other drives nearby; `distance_pairs`) instead of pairs along
    one drive."""
    kw = dict(samples=samples, split=split, val_fraction=val_fraction, max_goal_frames=max_goal_frames, seed=seed,
              progress=progress, direction=direction, cross=cross)  # fmt: skip
    if reference is not None:  # before minutes of measuring
        if "distance" not in reference.config.heads:
            raise ConfigError("the reference has no distance head (heads.distance off): there is nothing to read")
        if reference.config.context_frames != policy.config.context_frames:
            raise ConfigError(
                f"the reference takes {reference.config.context_frames} context frames and this checkpoint "
                f"{policy.config.context_frames}: the two would read different pairs; choose a reference like it"
            )
    pred, true = distance_pairs(policy, data, **kw)
    target = None  # the truth
    if reference is not None:
        ref_raw, ref_true = distance_pairs(reference, data, **kw)
        if not np.array_equal(ref_true, true):
            raise ConfigError("the reference drew other pairs than the checkpoint (a different max_goal_frames or "
                              "data?); both must read the same pairs")  # fmt: skip
        cal = reference.config.distance_calibration
        target = ref_raw if cal is None else cal(ref_raw).astype(np.float64)  # what the reference reports
    fit = {"data": [str(d) for d in data], "split": split, "pairs": int(pred.size), "max_goal_frames": max_goal_frames,
           "seed": seed, "direction": direction}  # fmt: skip
    if cross:
        fit["pairs_from"] = PAIRS_FILE  # frames of other drives, not one drive's
    if reference is not None:
        fit["onto_reference"] = reference_name or "a Policy"

    def fit_on(index: np.ndarray, min_pairs: int = 50, record: dict | None = None) -> DistanceCalibration:
        own = fit_distance_calibration(pred[index], true[index], knots=knots, min_pairs=min_pairs, fit=record)
        if target is None:
            return own
        ref = fit_distance_calibration(target[index], true[index], knots=knots, min_pairs=min_pairs)
        return compose_onto_reference(own, ref, record)

    cal = fit_on(np.arange(pred.size), record=fit)
    half = np.random.default_rng(seed + 1).permutation(pred.size)
    a, b = half[: pred.size // 2], half[pred.size // 2 :]
    held = fit_on(a, min_pairs=min(50, a.size))
    goal = true if target is None else target
    report = {
        "raw": distance_errors(pred, true, against=target),
        "calibrated": distance_errors(cal(pred), true, against=target),
        "calibrated_held_out": distance_errors(held(pred[b]), true[b], against=None if target is None else target[b]),
        "median_abs_error_m": {"raw": round(float(np.median(np.abs(pred - goal))), 3),
                               "calibrated": round(float(np.median(np.abs(cal(pred) - goal))), 3),
                               "calibrated_held_out": round(float(np.median(np.abs(held(pred[b]) - goal[b]))), 3)},
    }  # fmt: skip
    if target is not None:
        report["errors_against"] = "reference"
    cal = DistanceCalibration(cal.predicted, cal.true, {**fit, "median_abs_error_m": report["median_abs_error_m"]})
    return CalibrationResult(cal, report, pred, true, target)


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """What `calibrate` found: the fitted calibration, its report, and the pairs it used: the head's metres, the
    true metres and, calibrated onto a reference, the reference's metres (else None)."""

    calibration: DistanceCalibration
    report: dict[str, Any]
    predicted: np.ndarray
    true: np.ndarray
    reference: np.ndarray | None = None


def _pyplot():
    """matplotlib's pyplot on the Agg backend, or a ConfigError saying how to install it."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ConfigError("--plot needs matplotlib: pip install matplotlib (or pignav-sdk[demo])") from None
    return plt


def plot_calibration(result: CalibrationResult, path: str | Path, title: str = "") -> Path:
    """A PNG: the pairs (true metres, or the reference's, against the head's), the fitted curve and the identity.
    Needs matplotlib."""
    plt = _pyplot()
    onto = result.reference is not None
    pred, cal = result.predicted, result.calibration
    true = result.reference if onto else result.true
    top = float(max(np.percentile(pred, 99), np.percentile(true, 99), 1.0))
    fig, ax = plt.subplots(figsize=(5.2, 4.6), dpi=110)
    ax.scatter(pred, true, s=4, alpha=0.25, color="tab:blue", label=f"pairs ({pred.size})")
    xs = np.linspace(0, top, 200)
    ax.plot(xs, cal(xs), color="tab:red", lw=2, label="calibration")
    ax.plot(cal.predicted, cal.true, "o", color="tab:red", ms=4)
    ax.plot([0, top], [0, top], "--", color="0.4", lw=1, label="identity (no calibration)")
    ylabel = "the reference reads (m)" if onto else "true path distance (m)"
    ax.set(xlim=(0, top), ylim=(0, top), xlabel="distance head reads (m)", ylabel=ylabel,
           title=title or "distance calibration")  # fmt: skip
    m = result.report["median_abs_error_m"]
    ax.text(0.98, 0.03, f"median |error|: raw {m['raw']:.2f} m,\nheld-out calibrated {m['calibrated_held_out']:.2f} m",
            transform=ax.transAxes, ha="right", va="bottom", fontsize=8)  # fmt: skip
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def write_calibrated(source: Path, out: Path, calibration: DistanceCalibration) -> Path:
    """A copy of checkpoint `source` in `out` whose config carries `calibration` (weights copied unchanged)."""
    meta = read_config(source)
    if out.resolve() == source.resolve():
        raise ConfigError(f"--out {out} is the checkpoint itself; write the calibrated copy to a new folder")
    if out.exists() and any(out.iterdir()):
        raise ConfigError(f"--out {out} exists and is not empty; choose a new folder (nothing was written)")
    weights = source / meta.get("weights", {}).get("file", "model.safetensors")
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy2(weights, out / weights.name)
    meta = dict(meta)
    meta["config"] = {**meta["config"], "distance_calibration": calibration.to_dict()}
    prov = dict(meta.get("provenance") or {})
    prov["calibrated_from"] = str(source)
    meta["provenance"] = prov
    (out / "config.json").write_text(json.dumps(meta, indent=2) + "\n")
    return out


def _table(report: dict[str, Any]) -> str:
    against = "the reference's reading" if report.get("errors_against") == "reference" else "true"
    head = f"true distance   pairs   median error (predicted - {against}), m: raw / calibrated / held-out half"
    lines = [head]
    for raw, cal, held in zip(report["raw"], report["calibrated"], report["calibrated_held_out"], strict=True):
        hi = "  inf" if raw["true_to_m"] is None else f"{raw['true_to_m']:5.1f}"
        span = f"{raw['true_from_m']:4.1f} -{hi} m"
        if not raw["pairs"]:
            lines.append(f"{span}   {0:5d}   -")
            continue
        h = f"{held['median_error_m']:+.2f}" if held["pairs"] else "-"
        lines.append(f"{span}   {raw['pairs']:5d}   {raw['median_error_m']:+.2f} / {cal['median_error_m']:+.2f} / {h}")
    m = report["median_abs_error_m"]
    lines.append(f"median absolute error, m: raw {m['raw']:.3f}, calibrated {m['calibrated']:.3f}, "
                 f"held-out half {m['calibrated_held_out']:.3f}")  # fmt: skip
    return "\n".join(lines)


def cmd_calibrate(args: argparse.Namespace) -> int:
    from ..policy import Policy

    source = resolve(args.checkpoint)
    if args.out and Path(args.out).exists() and (not Path(args.out).is_dir() or any(Path(args.out).iterdir())):
        raise ConfigError(f"--out {args.out} exists and is not an empty folder; choose a new folder (nothing was "
                          "measured or written)")
    if args.plot:
        _pyplot()  # before minutes of measuring
    reference = Policy.from_pretrained(resolve(args.reference)) if args.reference else None
    policy = Policy.from_pretrained(source)
    if args.threads:
        torch.set_num_threads(args.threads)
    result = calibrate(policy, args.data, samples=args.samples, knots=args.knots, split=args.split,
                       val_fraction=args.val_fraction, max_goal_frames=args.max_goal_frames, seed=args.seed,
                       progress=not args.quiet, direction=args.direction, reference=reference,
                       reference_name=args.reference, cross=args.cross)  # fmt: skip
    cal, report = result.calibration, result.report
    print(_table(report))
    knots = ", ".join(f"{p:.2f}->{t:.2f}" for p, t in zip(cal.predicted, cal.true, strict=True))
    onto = f"{args.reference}'s m" if reference is not None else "true m"
    print(f"calibration (head's m -> {onto}): {knots}")
    if args.json:
        Path(args.json).write_text(json.dumps({"calibration": cal.to_dict(), **report}, indent=2) + "\n")
    if args.out:
        out = write_calibrated(source, Path(args.out), cal)
        print(f"wrote {out} (weights unchanged; Policy.from_pretrained({str(out)!r}) applies the calibration)")
    if args.plot:
        title = f"{args.checkpoint} ({args.direction}{', other drives' if args.cross else ''})"
        print(f"wrote {plot_calibration(result, args.plot, title)}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="fit a checkpoint's distance calibration on held-out trajectories",
        description=(
            "Fit a monotone map from the distance head's metres to the true path metres on observation / goal "
            "pairs of GNM-layout trajectories, print the errors before and after (per true-distance bin; the "
            "held-out column fits on half the pairs and measures the other half), and write a copy of the "
            "checkpoint that carries it: Policy then applies it to every predicted distance, so stopping, "
            "topological maps and the navigator read calibrated metres. Example: pignav calibrate "
            "runs/ft/last --data data/my_robot --split all --out runs/ft/calibrated"
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("checkpoint", help="a bundled checkpoint name or a checkpoint directory")
    p.add_argument("--data", action="append", required=True, metavar="DIR[:SPACING]",
                   help="a GNM-layout dataset folder (repeatable), as for pignav train")
    p.add_argument("--out", default=None,
                   help="write the calibrated checkpoint here (a new or empty folder); without it, only report")
    p.add_argument("--split", default="val", choices=["train", "val", "all"],
                   help="which trajectories: 'val' are those pignav train held out with the same --val-fraction; "
                        "'all' for data the checkpoint never trained on")
    p.add_argument("--val-fraction", type=float, default=0.05, help="as pignav train's (which trajectories are val)")
    p.add_argument("--samples", type=int, default=4000, help="observation / goal pairs to draw")
    p.add_argument("--knots", type=int, default=12, help="knots of the piecewise-linear map (quantiles of the head)")
    p.add_argument("--max-goal-frames", type=int, default=40,
                   help="goals are drawn up to this many frames ahead (the distances the calibration covers)")
    p.add_argument("--direction", default="forward", choices=list(DIRECTIONS),
                   help="forward: the goal ahead, as in training; backward: observation and goal swapped (the goal "
                        "behind); both: the mean of the two, as topological maps and the navigator score places")
    p.add_argument("--reference", default=None, metavar="CKPT",
                   help="calibrate onto this checkpoint's readings instead of true metres: each reading maps to "
                        "what CKPT reports for the same true distance, so thresholds tuned with it (the bundled "
                        "stack's map and navigator defaults, tuned with pignav-sim-apt0) mean the same for this "
                        "checkpoint; both read the same pairs")
    p.add_argument("--cross", action="store_true",
                   help="read the folders' pairs.json instead (frames of other drives near the observation, with "
                        "the path between them; `pignav-demo pairs` writes it): how the head ranks the nearby "
                        "places of other passes, as a topological map compares them")
    p.add_argument("--seed", type=int, default=0, help="which pairs are drawn")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the calibration and report as JSON")
    p.add_argument("--plot", default=None, metavar="PNG",
                   help="also draw the pairs and the fitted curve (needs matplotlib, part of pignav-sdk[demo])")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_calibrate)
