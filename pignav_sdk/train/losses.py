"""The paper's training objective, one term per head.

D(p, q) = (x - x')^2 + (y - y')^2 + (cos - cos')^2 + (sin - sin')^2 for poses p, q in normalised units.

* waypoints: D summed over the N waypoints (optionally weighted per waypoint: ``waypoint_weights``, see below);
* relative_pose: D of the goal pose;
* distance: squared error of the path distance (normalised units); for a negative sample (a look-alike goal
  elsewhere, whose path distance is unknown but at least its straight-line distance) the squared shortfall
  below that bound;
* global_path: D summed over the N global-path poses.

Each term is averaged over the batch; the total is the weighted sum of the enabled terms.

``waypoint_weights`` (N floats, default all 1: the paper) weights the waypoints' D one by one. In normalised
units an angular error at waypoint k costs about k^2 times what it costs at waypoint 1, so the paper's sum is
dominated by the far waypoints, while a robot that re-plans every step only ever drives the first one or two.
Weights such as ``1 + c / k^2`` give the near waypoints (the steering) back their share.

``pose_weights`` (4 floats for x, y, cos, sin; default all 1: the paper) weights the components of D in every pose
term (waypoints, relative pose, global path). Forward motion dominates navigation data, so most of D is in x and
cos; weighting y and sin asks for the sideways part (which way to turn, which side the goal is on) more strongly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch

from ..config import HEAD_NAMES
from ..errors import ConfigError

DEFAULT_WEIGHTS: dict[str, float] = {name: 1.0 for name in HEAD_NAMES}


def pose_distance(pred: torch.Tensor, target: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
    """D(p, q) over the last dimension: (..., 4) x (..., 4) -> (...); `weights` (4,) weights x, y, cos, sin."""
    sq = (pred - target) ** 2
    return (sq if weights is None else sq * weights).sum(dim=-1)


def _check_weights(name: str, weights, what: str, n: int | None, for_what: str) -> tuple[float, ...] | None:
    """`weights` as a tuple of `n` (any number if None) finite floats >= 0, not all 0 (None stays None); else a
    ConfigError naming `name`, saying what the values are for (`what`) and why `n` of them (`for_what`)."""
    if weights is None:
        return None
    try:
        if isinstance(weights, (str, bytes)):
            raise TypeError
        out = tuple(float(w) for w in weights)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a list of numbers ({what}), got {weights!r}") from None
    if n is not None and len(out) != n:
        raise ConfigError(f"{name} has {len(out)} values but {for_what}; give {n}, {what}: got {list(out)}")
    if not out or any(not (w >= 0 and w < float("inf")) for w in out) or not any(out):
        raise ConfigError(f"{name} must be finite numbers >= 0, not all 0 ({what}), got {list(out)}")
    return out


def check_pose_weights(weights) -> tuple[float, float, float, float] | None:
    """`weights` (x, y, cos, sin) as a tuple of 4 finite floats >= 0, not all 0 (None stays None)."""
    return _check_weights("pose_weights", weights, "one each for x, y, cos, sin", 4, "a pose has 4 components")  # type: ignore[return-value]


def check_waypoint_weights(weights, num_waypoints: int | None = None) -> tuple[float, ...] | None:
    """`weights` as a tuple of finite floats >= 0, one per waypoint when `num_waypoints` is given (None stays None)."""
    return _check_weights(
        "waypoint_weights", weights, "one per waypoint", num_waypoints,
        f"the model predicts {num_waypoints} waypoints",
    )


def loss_terms(
    pred: Mapping[str, torch.Tensor],
    target: Mapping[str, torch.Tensor],
    waypoint_weights: Sequence[float] | None = None,
    pose_weights: Sequence[float] | None = None,
) -> dict[str, torch.Tensor]:
    """Per-head losses (batch means) for every head present in `pred`.

    `waypoint_weights` (one per waypoint; None: all 1) weights each waypoint's D in the waypoints term;
    `pose_weights` (x, y, cos, sin; None: all 1) weights D's components in every pose term.

    Samples with ``target["negative"] == 1`` (a look-alike goal elsewhere; see `pignav_sdk.train.dataset`) count
    only in the distance term, as a one-sided penalty ``max(0, bound - pred)^2`` below their lower bound; samples
    with ``target["backward"] == 1`` (observation and goal swapped) or ``target["cross"] == 1`` (the goal another
    drive's frame nearby) count only in the distance term, exactly; the pose terms average over the other samples.
    """
    neg = target.get("negative")
    neg = None if neg is None else neg > 0.5  # all False: the same terms as without the mask
    # read backward (the goal behind) or across drives: the distance only, an exact target
    skip = neg
    for key in ("backward", "cross"):
        flag = target.get(key)
        if flag is not None:
            skip = flag > 0.5 if skip is None else skip | (flag > 0.5)
    terms = {}
    pw = check_pose_weights(pose_weights)
    for name, p in pred.items():
        t = target[name].to(p.dtype)
        if name == "distance":
            err = p - t if neg is None else torch.where(neg, torch.clamp(t - p, min=0), p - t)
            terms[name] = (err**2).mean()
            continue
        cw = None if pw is None else torch.as_tensor(pw, dtype=p.dtype, device=p.device)
        if name == "waypoints" and waypoint_weights is not None:
            w = torch.as_tensor(check_waypoint_weights(waypoint_weights, p.shape[-2]), dtype=p.dtype, device=p.device)
            per_sample = (pose_distance(p, t, cw) * w).sum(dim=-1)
        elif name in ("waypoints", "global_path"):
            per_sample = pose_distance(p, t, cw).sum(dim=-1)  # (B, N) -> (B,)
        elif name == "relative_pose":
            per_sample = pose_distance(p, t, cw)
        else:
            raise ConfigError(f"no loss is defined for head {name!r}; known heads: {HEAD_NAMES}")
        if skip is None:
            terms[name] = per_sample.mean()
        else:
            keep = (~skip).to(per_sample.dtype)
            terms[name] = (per_sample * keep).sum() / keep.sum().clamp(min=1)
    return terms


def check_loss_weights(weights: Mapping[str, float] | None, heads: Sequence[str] | None = None) -> dict[str, float]:
    """`weights` (head name -> weight) checked: known heads, finite numbers >= 0, and, given the model's `heads`, at
    least one of its terms switched on. Returns them as a dict of floats."""
    weights = dict(weights or {})
    unknown = set(weights) - set(HEAD_NAMES)
    if unknown:
        raise ConfigError(f"loss weights for unknown heads {sorted(unknown)}; known heads: {HEAD_NAMES}")
    for name, value in weights.items():
        try:
            number = float(value) if not isinstance(value, (bool, str, bytes)) else math.nan
        except (TypeError, ValueError):
            number = math.nan
        if not (math.isfinite(number) and number >= 0):
            raise ConfigError(f"loss weight of {name!r} must be a number >= 0 (0 switches the term off), got {value!r}")
        weights[name] = number
    if heads is not None and all({**DEFAULT_WEIGHTS, **weights}[h] == 0 for h in heads):
        raise ConfigError(
            f"every loss term of this model's heads {tuple(heads)} is switched off (weight 0): nothing would train; "
            "give at least one a weight > 0"
        )
    return weights


def pignav_loss(
    pred: Mapping[str, torch.Tensor],
    target: Mapping[str, torch.Tensor],
    weights: Mapping[str, float] | None = None,
    waypoint_weights: Sequence[float] | None = None,
    pose_weights: Sequence[float] | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """(total loss, {head: float term}) for the heads in `pred`; a weight of 0 switches a term off.
    `waypoint_weights`: one weight per waypoint inside the waypoints term (None: all 1, the paper);
    `pose_weights`: x, y, cos, sin inside every pose term (None: all 1, the paper)."""
    weights = {**DEFAULT_WEIGHTS, **check_loss_weights(weights)}
    terms = loss_terms(pred, target, waypoint_weights, pose_weights)
    total = sum(weights[name] * value for name, value in terms.items() if weights[name] != 0)
    return total, {name: float(value.detach()) for name, value in terms.items()}
