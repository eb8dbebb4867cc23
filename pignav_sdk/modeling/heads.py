"""Output heads on the encoder's CLS feature; one small module per head: ``forward(feature)`` =
``finish(mlp(feature))`` (inference copies may run every head's MLP at once, `pignav_sdk.precision.FusedHeads`).

All heads predict in *normalised* units (metres / metric_waypoint_spacing). A pose is the 4-vector
``[dx, dy, cos dyaw, sin dyaw]`` relative to the robot at observation time; the (cos, sin) pair is
projected onto the unit circle so that yaw = atan2(sin, cos) is always well defined.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def _mlp(in_dim: int, hidden: int, out_dim: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(),
                         nn.Linear(hidden, out_dim))


def _unit_circle(poses: torch.Tensor) -> torch.Tensor:
    """(..., 4) -> (..., 4) with the last two entries (cos, sin) scaled to norm 1."""
    return torch.cat([poses[..., :2], F.normalize(poses[..., 2:], dim=-1, eps=1e-6)], dim=-1)


class PoseSequenceHead(nn.Module):
    """(B, D) feature -> (B, N, 4) poses: the waypoints or the global path."""

    def __init__(self, in_dim: int, hidden: int, num_poses: int) -> None:
        super().__init__()
        self.num_poses = num_poses
        self.mlp = _mlp(in_dim, hidden, num_poses * 4)

    def forward(self, feature: torch.Tensor) -> torch.Tensor:
        return self.finish(self.mlp(feature))

    def finish(self, out: torch.Tensor) -> torch.Tensor:
        """The MLP's (B, 4N) output -> (B, N, 4) poses."""
        return _unit_circle(out.reshape(-1, self.num_poses, 4))


class PoseHead(nn.Module):
    """(B, D) feature -> (B, 4): the goal's pose relative to the robot."""

    def __init__(self, in_dim: int, hidden: int) -> None:
        super().__init__()
        self.mlp = _mlp(in_dim, hidden, 4)

    def forward(self, feature: torch.Tensor) -> torch.Tensor:
        return self.finish(self.mlp(feature))

    def finish(self, out: torch.Tensor) -> torch.Tensor:
        """The MLP's (B, 4) output -> (B, 4) pose."""
        return _unit_circle(out)


class DistanceHead(nn.Module):
    """(B, D) feature -> (B,): path distance to the goal."""

    def __init__(self, in_dim: int, hidden: int) -> None:
        super().__init__()
        self.mlp = _mlp(in_dim, hidden, 1)

    def forward(self, feature: torch.Tensor) -> torch.Tensor:
        return self.finish(self.mlp(feature))

    def finish(self, out: torch.Tensor) -> torch.Tensor:
        """The MLP's (B, 1) output -> (B,) distance."""
        return out.squeeze(-1)
