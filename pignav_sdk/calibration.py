"""Distance calibration: a monotone map from the distance head's metres to the metres a robot really drives.

A distance head trained on one data mix can read long or short on another (a fine-tune with look-alike negatives
read 1.39 m at a true 1 m where its ancestor read 0.60 m; docs/training.md, "Session 41"). Everything downstream
(stopping, topological-map closures and links, the navigator's consensus) compares that number with thresholds in
metres, so a checkpoint may carry a :class:`DistanceCalibration`, fitted on held-out trajectories with
`pignav calibrate` (or :func:`fit_distance_calibration` on your own pairs). `Policy` applies it to every
``distance`` it returns; without one (every checkpoint before it, the bundled ones included) distances are the
head's own.

The map is piecewise linear through knots ``(predicted[k], true[k])``, both non-decreasing, with a first knot at
(0, 0); above the last knot it keeps the last knot's ratio (``d * true[-1] / predicted[-1]``), so it stays
continuous, monotone and zero at zero everywhere. `fit_distance_calibration` places the knots at quantiles of the
predicted distance and puts each at the median true distance of the pairs around it, made monotone by pooling
adjacent violators: the calibrated distance is the typical true distance of places the head gives that reading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ConfigError

#: Most knots a calibration may have (a curve, not a lookup table of the fitting set).
MAX_KNOTS = 64


def _knots(values: Any, name: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ConfigError(f"distance_calibration.{name} must be a list of numbers (metres), got {values!r}") from None
    if not all(math.isfinite(v) and v >= 0 for v in out):
        raise ConfigError(f"distance_calibration.{name} must be finite metres >= 0, got {list(out)}")
    if any(b < a for a, b in zip(out, out[1:], strict=False)):
        raise ConfigError(f"distance_calibration.{name} must be non-decreasing, got {list(out)}")
    return out


@dataclass(frozen=True)
class DistanceCalibration:
    """Predicted metres -> true metres, piecewise linear through ``(predicted[k], true[k])``.

    Args:
        predicted: knot positions on the head's scale, metres, strictly increasing, the first 0.
        true: the true distance at each knot, metres, non-decreasing, the first 0.
        fit: what the calibration was fitted on and how well (free-form, JSON-serialisable; `pignav calibrate`
            records its data, sample count and errors before and after). Not used to compute anything.
    """

    predicted: tuple[float, ...]
    true: tuple[float, ...]
    fit: dict[str, Any] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        pred, true = _knots(self.predicted, "predicted"), _knots(self.true, "true")
        object.__setattr__(self, "predicted", pred)
        object.__setattr__(self, "true", true)
        if not 2 <= len(pred) <= MAX_KNOTS or len(true) != len(pred):
            raise ConfigError(
                f"distance_calibration needs 2..{MAX_KNOTS} knots, as many 'true' as 'predicted' values; got "
                f"{len(pred)} predicted and {len(true)} true"
            )
        if pred[0] != 0.0 or true[0] != 0.0:
            raise ConfigError(f"distance_calibration's first knot must be (0, 0), got ({pred[0]}, {true[0]})")
        if any(b <= a for a, b in zip(pred, pred[1:], strict=False)):
            raise ConfigError(f"distance_calibration.predicted must be strictly increasing, got {list(pred)}")
        if true[-1] <= 0:
            raise ConfigError("distance_calibration.true must end above 0 m (a calibration that maps everything to 0)")
        if self.fit is not None and not isinstance(self.fit, dict):
            raise ConfigError(f"distance_calibration.fit must be a JSON object or null, got {type(self.fit).__name__}")

    def __call__(self, distance: np.ndarray | float) -> np.ndarray:
        """Calibrate metres (any shape; negative readings count as 0). Returns float32 metres."""
        d = np.maximum(np.asarray(distance, dtype=np.float64), 0.0)
        pred, true = np.asarray(self.predicted), np.asarray(self.true)
        out = np.interp(d, pred, true)
        above = d > pred[-1]
        if np.any(above):
            out = np.where(above, d * (true[-1] / pred[-1]), out)
        return out.astype(np.float32)

    def inverse(self, distance: np.ndarray | float) -> np.ndarray:
        """The head's reading whose calibrated value is `distance` (metres; flat stretches give their lowest)."""
        d = np.maximum(np.asarray(distance, dtype=np.float64), 0.0)
        pred, true = np.asarray(self.predicted), np.asarray(self.true)
        # np.interp needs increasing x: take each flat run of `true` at its first knot
        keep = np.concatenate([[True], np.diff(true) > 0])
        out = np.interp(d, true[keep], pred[keep])
        above = d > true[-1]
        if np.any(above):
            out = np.where(above, d * (pred[-1] / true[-1]), out)
        return out.astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {"predicted": [round(v, 4) for v in self.predicted],
                                "true": [round(v, 4) for v in self.true]}  # fmt: skip
        if self.fit is not None:
            data["fit"] = self.fit
        return data

    @classmethod
    def from_dict(cls, data: Any) -> DistanceCalibration:
        if isinstance(data, DistanceCalibration):
            return data
        if not isinstance(data, dict):
            raise ConfigError(f"distance_calibration: expected a JSON object, got {type(data).__name__}")
        unknown = sorted(set(data) - {"predicted", "true", "fit"})
        if unknown:
            raise ConfigError(f"distance_calibration: unknown field(s) {unknown}; known: fit, predicted, true")
        missing = sorted({"predicted", "true"} - set(data))
        if missing:
            raise ConfigError(f"distance_calibration: missing {missing} (lists of metres)")
        return cls(data["predicted"], data["true"], data.get("fit"))


def _pool_adjacent_violators(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The non-decreasing sequence closest to `y` in weighted least squares (isotonic regression)."""
    blocks: list[list[float]] = []  # [mean, weight, count]
    for yi, wi in zip(y, w, strict=True):
        blocks.append([float(yi), float(wi), 1])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            m2, w2, n2 = blocks.pop()
            m1, w1, n1 = blocks.pop()
            blocks.append([(m1 * w1 + m2 * w2) / (w1 + w2), w1 + w2, n1 + n2])
    return np.concatenate([np.full(int(n), m) for m, _, n in blocks])


def fit_distance_calibration(
    predicted: Any, true: Any, *, knots: int = 12, min_pairs: int = 50, fit: dict[str, Any] | None = None
) -> DistanceCalibration:
    """Fit a :class:`DistanceCalibration` to pairs of (head's metres, true metres) of the same frame pairs.

    Args:
        predicted, true: 1-D sequences of equal length, metres (`predicted` may hold small negatives: read as 0).
        knots: interior knots, placed at evenly spaced quantiles of `predicted` (each knot is the median true
            distance of the pairs between its neighbouring quantiles).
        min_pairs: fewest pairs accepted (a curve from a handful of pairs calibrates nothing).
        fit: recorded as the calibration's ``fit`` (where the pairs came from).
    """
    pred = np.maximum(np.asarray(predicted, dtype=np.float64).reshape(-1), 0.0)
    tru = np.asarray(true, dtype=np.float64).reshape(-1)
    if pred.shape != tru.shape:
        raise ConfigError(f"predicted and true must have the same length, got {pred.size} and {tru.size}")
    if not (np.all(np.isfinite(pred)) and np.all(np.isfinite(tru)) and np.all(tru >= 0)):
        raise ConfigError("predicted and true distances must be finite, and true distances >= 0 metres")
    if isinstance(knots, bool) or not isinstance(knots, int) or not 1 <= knots <= MAX_KNOTS - 2:
        raise ConfigError(f"knots must be an integer in 1..{MAX_KNOTS - 2}, got {knots!r}")
    if pred.size < max(min_pairs, 2 * knots):
        raise ConfigError(
            f"{pred.size} pairs are too few to fit {knots} knots (need at least {max(min_pairs, 2 * knots)}); "
            "give more samples or fewer knots"
        )
    order = np.argsort(pred, kind="stable")
    pred, tru = pred[order], tru[order]
    edges = np.linspace(0, pred.size, knots + 1).round().astype(int)
    xs, ys, ws = [], [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        xs.append(float(np.median(pred[a:b])))
        ys.append(float(np.median(tru[a:b])))
        ws.append(b - a)
    ys = _pool_adjacent_violators(np.asarray(ys), np.asarray(ws, dtype=np.float64))
    # knots must be strictly increasing in the head's metres: merge ties (a head that saturates)
    px, py = [0.0], [0.0]
    for x, y in zip(xs, ys, strict=True):
        if x > px[-1] + 1e-3:  # a new knot (knots are stored to 4 decimals)
            px.append(x)
            py.append(float(y))
        elif len(px) > 1:  # a tie with the last knot (a head that saturates): keep the larger truth
            py[-1] = max(py[-1], float(y))
        # a tie with the origin: the first knot stays (0, 0)
    if len(px) < 2:
        raise ConfigError(
            f"the distance head reads about the same ({float(np.median(pred)):.3f} m) for every pair: there is no "
            "curve to fit (an untrained head?); calibrate a trained checkpoint"
        )
    if py[-1] <= 0:
        raise ConfigError(
            "every true distance is 0: there is no curve to fit; check that the data holds goals at several distances"
        )
    return DistanceCalibration(tuple(px), tuple(py), fit)


def compose_onto_reference(
    calibration: DistanceCalibration, reference: DistanceCalibration, fit: dict[str, Any] | None = None
) -> DistanceCalibration:
    """A calibration from one head's metres onto another head's metres: each reading ``d`` goes to the reading
    whose `reference` calibration gives the same true distance, ``reference.inverse(calibration(d))``.

    Both calibrations must map onto the same truth (fitted on the same pairs). Thresholds tuned with the
    reference head (a topological map's, a stopping rule's) then mean for this head what they meant for it. The
    knots are those of `calibration` and the places where `reference` has its own, so the composition is exact
    between them. Where `reference`'s curve is flat (readings that do not tell those distances apart) its inverse
    answers the run's first reading, so a flat stretch of either curve becomes a flat stretch of the result."""
    own = np.asarray(calibration.predicted)
    theirs = calibration.inverse(np.asarray(reference.true)).astype(np.float64)
    xs = np.unique(np.concatenate([own, theirs]))
    keep = np.concatenate([[True], np.diff(xs) > 1e-3])  # knots are stored to 4 decimals: no near-duplicates
    xs = xs[keep]
    if xs.size > MAX_KNOTS:  # two long curves: an even subset, the first and last kept
        xs = xs[np.unique(np.linspace(0, xs.size - 1, MAX_KNOTS).round().astype(int))]
    ys = np.maximum.accumulate(reference.inverse(calibration(xs)).astype(np.float64))  # flat runs of either curve
    return DistanceCalibration(tuple(float(x) for x in xs), tuple(float(y) for y in ys), fit)


def distance_errors(predicted: Any, true: Any, bins: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, math.inf),
                    *, against: Any = None) -> list[dict[str, Any]]:  # fmt: skip
    """Per bin of true distance: pair count, median predicted, median absolute error and median signed error
    (predicted - true), metres. For reports (`pignav calibrate` prints them before and after).

    `against`: measure the errors against these values (another head's readings of the same pairs) instead of
    `true`, still binned by the true distance."""
    pred = np.asarray(predicted, dtype=np.float64).reshape(-1)
    tru = np.asarray(true, dtype=np.float64).reshape(-1)
    ref = tru if against is None else np.asarray(against, dtype=np.float64).reshape(-1)
    if not pred.shape == tru.shape == ref.shape:
        raise ConfigError(f"predicted, true and against must have the same length, got {pred.size}, {tru.size}, "
                          f"{ref.size}")  # fmt: skip
    rows = []
    for lo, hi in zip(bins[:-1], bins[1:], strict=True):
        m = (tru >= lo) & (tru < hi)
        n = int(m.sum())
        row: dict[str, Any] = {"true_from_m": lo, "true_to_m": None if math.isinf(hi) else hi, "pairs": n}
        if n:
            err = pred[m] - ref[m]
            row.update(median_true_m=round(float(np.median(tru[m])), 3),
                       median_predicted_m=round(float(np.median(pred[m])), 3),
                       median_abs_error_m=round(float(np.median(np.abs(err))), 3),
                       median_error_m=round(float(np.median(err)), 3))  # fmt: skip
            if against is not None:
                row["median_against_m"] = round(float(np.median(ref[m])), 3)
        rows.append(row)
    return rows
