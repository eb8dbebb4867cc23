"""The one place that converts between the model's normalised poses and metric poses.

Normalised pose: ``[dx, dy, cos dyaw, sin dyaw]`` with dx, dy in units of `metric_waypoint_spacing`.
Metric pose: ``[x, y, yaw]`` in metres and radians, robot frame (x forward, y left, yaw counter-clockwise).
"""

from __future__ import annotations

import numpy as np


def pose4_to_metric(pose4: np.ndarray, spacing: float) -> np.ndarray:
    """(..., 4) normalised [dx, dy, cos, sin] -> (..., 3) float32 [x m, y m, yaw rad]."""
    pose4 = np.asarray(pose4, dtype=np.float64)
    out = np.empty(pose4.shape[:-1] + (3,), dtype=np.float32)
    out[..., :2] = pose4[..., :2] * spacing
    out[..., 2] = np.arctan2(pose4[..., 3], pose4[..., 2])
    return out


def metric_to_pose4(pose: np.ndarray, spacing: float) -> np.ndarray:
    """(..., 3) [x m, y m, yaw rad] -> (..., 4) float32 normalised [dx, dy, cos, sin]."""
    pose = np.asarray(pose, dtype=np.float64)
    out = np.empty(pose.shape[:-1] + (4,), dtype=np.float32)
    out[..., :2] = pose[..., :2] / spacing
    out[..., 2] = np.cos(pose[..., 2])
    out[..., 3] = np.sin(pose[..., 2])
    return out


def distance_to_metric(distance: np.ndarray | float, spacing: float) -> np.ndarray:
    """Normalised path distance -> metres (clamped at 0: a path length cannot be negative)."""
    return np.maximum(np.asarray(distance, dtype=np.float64) * spacing, 0.0).astype(np.float32)


def relative_poses(positions: np.ndarray, yaws: np.ndarray, origin: int | tuple) -> np.ndarray:
    """World-frame trajectory -> poses relative to the pose at `origin`.

    positions: (T, 2) metres in a world frame; yaws: (T,) radians. Returns (T, 3) [x, y, yaw] of every
    pose expressed in the robot frame at index `origin` (x forward, y left), yaw wrapped to [-pi, pi].
    """
    positions = np.asarray(positions, dtype=np.float64)
    yaws = np.asarray(yaws, dtype=np.float64)
    x0, y0 = positions[origin]
    yaw0 = yaws[origin]
    c, s = np.cos(yaw0), np.sin(yaw0)
    dx, dy = positions[:, 0] - x0, positions[:, 1] - y0
    out = np.empty((len(positions), 3), dtype=np.float64)
    out[:, 0] = c * dx + s * dy
    out[:, 1] = -s * dx + c * dy
    out[:, 2] = np.arctan2(np.sin(yaws - yaw0), np.cos(yaws - yaw0))
    return out
