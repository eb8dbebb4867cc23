"""The paper's training objective, one term per head.

D(p, q) = (x - x')^2 + (y - y')^2 + (cos - cos')^2 + (sin - sin')^2 for poses p, q in normalised units.

* waypoints: D summed over the N waypoints;
* relative_pose: D of the goal pose;
* distance: squared error of the path distance (normalised units); for a negative sample (a look-alike goal
  elsewhere, whose path distance is unknown but at least its straight-line distance) the squared shortfall
  below that bound;
* global_path: D summed over the N global-path poses.

Each term is averaged over the batch; the total is the weighted sum of the enabled terms.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from ..config import HEAD_NAMES
from ..errors import ConfigError

DEFAULT_WEIGHTS: dict[str, float] = {name: 1.0 for name in HEAD_NAMES}


def pose_distance(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """D(p, q) over the last dimension: (..., 4) x (..., 4) -> (...)."""
    return ((pred - target) ** 2).sum(dim=-1)


def loss_terms(pred: Mapping[str, torch.Tensor], target: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Per-head losses (batch means) for every head present in `pred`.

    Samples with ``target["negative"] == 1`` (a look-alike goal elsewhere; see `pignav_sdk.train.dataset`) count
    only in the distance term, as a one-sided penalty ``max(0, bound - pred)^2`` below their lower bound; the
    pose terms average over the other samples.
    """
    neg = target.get("negative")
    neg = None if neg is None else neg > 0.5  # all False: the same terms as without the mask
    terms = {}
    for name, p in pred.items():
        t = target[name].to(p.dtype)
        if name == "distance":
            err = p - t if neg is None else torch.where(neg, torch.clamp(t - p, min=0), p - t)
            terms[name] = (err**2).mean()
            continue
        if name in ("waypoints", "global_path"):
            per_sample = pose_distance(p, t).sum(dim=-1)  # (B, N) -> (B,)
        elif name == "relative_pose":
            per_sample = pose_distance(p, t)
        else:
            raise ConfigError(f"no loss is defined for head {name!r}; known heads: {HEAD_NAMES}")
        if neg is None:
            terms[name] = per_sample.mean()
        else:
            keep = (~neg).to(per_sample.dtype)
            terms[name] = (per_sample * keep).sum() / keep.sum().clamp(min=1)
    return terms


def pignav_loss(
    pred: Mapping[str, torch.Tensor],
    target: Mapping[str, torch.Tensor],
    weights: Mapping[str, float] | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """(total loss, {head: float term}) for the heads in `pred`; a weight of 0 switches a term off."""
    weights = {**DEFAULT_WEIGHTS, **(weights or {})}
    unknown = set(weights) - set(HEAD_NAMES)
    if unknown:
        raise ConfigError(f"loss weights for unknown heads {sorted(unknown)}; known heads: {HEAD_NAMES}")
    terms = loss_terms(pred, target)
    total = sum(weights[name] * value for name, value in terms.items() if weights[name] != 0)
    return total, {name: float(value.detach()) for name, value in terms.items()}
