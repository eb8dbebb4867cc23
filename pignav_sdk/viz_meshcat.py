"""Draw a `StepOutput` into an existing meshcat scene (for stacks that already visualise with meshcat).

    import meshcat
    from pignav_sdk.viz_meshcat import draw_step_output

    vis = meshcat.Visualizer()                  # or the one your Drake / Pinocchio stack already has
    out = policy.step(obs, goal)
    draw_step_output(vis["pignav"], out, robot_pose=(x, y, yaw))

Everything is drawn in the robot frame at the time of the observation (x forward, y left, z up; metres),
under one meshcat path whose transform is set to ``robot_pose`` (the robot's pose in the meshcat scene's
frame, as ``(x, y, yaw)`` or a 4x4 matrix), so the drawing lands where the robot was when it looked.

meshcat is an optional dependency of the SDK (``pip install meshcat``, or the ``demo`` extra); it is imported
only when one of these functions is called.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

WAYPOINT_COLOR = 0xFF7800
GLOBAL_PATH_COLOR = 0x0096FF
RELATIVE_POSE_COLOR = 0xE61E1E


def _meshcat():
    try:
        import meshcat.geometry as g
    except ImportError:
        raise ImportError(
            "pignav_sdk.viz_meshcat needs the meshcat package; install it with `pip install meshcat` "
            "(or `pip install pignav-sdk[demo]`)"
        ) from None
    return g


def pose_matrix(pose: Any, z: float = 0.0) -> np.ndarray:
    """``(x, y, yaw)`` (metres, radians) or a 4x4 homogeneous matrix -> 4x4 float64 matrix."""
    arr = np.asarray(pose, dtype=np.float64)
    if arr.shape == (4, 4):
        return arr.copy()
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"robot_pose must be (x, y, yaw) or a 4x4 matrix, got shape {arr.shape}")
    x, y, yaw = arr
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, z], [0, 0, 0, 1]], dtype=np.float64)


def _points(poses: np.ndarray, z: float) -> np.ndarray:
    """(N, 3) poses [x, y, yaw] -> (3, N) float32 positions at height z (meshcat wants columns)."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(p)):
        raise ValueError("poses to draw must be finite")
    return np.stack([p[:, 0], p[:, 1], np.full(len(p), z)]).astype(np.float32)


def _polyline(pts: np.ndarray) -> np.ndarray:
    """(3, N) points -> (3, 2(N-1)) segment endpoints for LineSegments."""
    return np.repeat(pts, 2, axis=1)[:, 1:-1]


def draw_waypoints(vis, waypoints: np.ndarray, *, color: int = WAYPOINT_COLOR, z: float = 0.05,
                   point_size: float = 0.08) -> None:
    """Draw (N, 3) robot-frame waypoints ``[x, y, yaw]`` (metres) as points joined from the robot's origin.

    Creates ``vis["points"]`` and ``vis["line"]``.
    """
    g = _meshcat()
    pts = _points(waypoints, z)
    vis["points"].set_object(g.Points(g.PointsGeometry(pts, color=_colors(pts, color)),
                                      g.PointsMaterial(size=point_size)))
    line = np.concatenate([np.array([[0.0], [0.0], [z]], np.float32), pts], axis=1)
    vis["line"].set_object(g.LineSegments(g.PointsGeometry(_polyline(line)),
                                          g.LineBasicMaterial(color=color, linewidth=2)))


def draw_global_path(vis, global_path: np.ndarray, *, color: int = GLOBAL_PATH_COLOR, z: float = 0.08) -> None:
    """Draw the (M, 3) robot-frame global path (poses equally spaced in time to the goal) as a line from the
    robot's origin, in ``vis["line"]``."""
    g = _meshcat()
    pts = np.concatenate([np.array([[0.0], [0.0], [z]], np.float32), _points(global_path, z)], axis=1)
    vis["line"].set_object(g.LineSegments(g.PointsGeometry(_polyline(pts)),
                                          g.LineBasicMaterial(color=color, linewidth=3)))


def draw_relative_pose(vis, relative_pose: np.ndarray, *, color: int = RELATIVE_POSE_COLOR, z: float = 0.02,
                       radius: float = 0.15) -> None:
    """Draw the predicted goal pose ``[x, y, yaw]`` (robot frame) as a flat disc with a heading tick."""
    g = _meshcat()
    x, y, yaw = (float(v) for v in np.asarray(relative_pose, dtype=np.float64).reshape(3))
    vis["disc"].set_object(g.Cylinder(0.01, radius), g.MeshLambertMaterial(color=color, opacity=0.6))
    # meshcat cylinders stand along +y; turn them to stand along +z
    rot = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)
    vis["disc"].set_transform(pose_matrix((x, y, 0.0), z) @ rot)
    tick = np.array([[x, x + 2 * radius * math.cos(yaw)], [y, y + 2 * radius * math.sin(yaw)], [z, z]], np.float32)
    vis["heading"].set_object(g.LineSegments(g.PointsGeometry(tick), g.LineBasicMaterial(color=color, linewidth=3)))


def draw_step_output(vis, out, *, robot_pose: Any | None = None, waypoint_color: int = WAYPOINT_COLOR,
                     global_path_color: int = GLOBAL_PATH_COLOR, relative_pose_color: int = RELATIVE_POSE_COLOR
                     ) -> None:
    """Draw one (single-step) `StepOutput` under the meshcat path ``vis``.

    Args:
        vis: a ``meshcat.Visualizer`` (usually a sub-path such as ``vis["pignav"]``); its children
            ``waypoints``, ``global_path`` and ``relative_pose`` are replaced on every call.
        out: the policy's output (``waypoints`` (N, 3); ``global_path`` / ``relative_pose`` if present).
        robot_pose: the robot's pose in the scene when the observation was taken, ``(x, y, yaw)`` or 4x4;
            ``None`` leaves ``vis``'s transform alone (e.g. when ``vis`` already is the robot's frame).
    """
    wps = np.asarray(out.waypoints)
    if wps.ndim != 2 or wps.shape[-1] != 3:
        raise ValueError(f"draw_step_output takes a single-step output with waypoints (N, 3), got {wps.shape}; "
                         "index a batched output first (out[i])")
    if robot_pose is not None:
        vis.set_transform(pose_matrix(robot_pose))
    draw_waypoints(vis["waypoints"], wps, color=waypoint_color)
    if getattr(out, "global_path", None) is not None:
        draw_global_path(vis["global_path"], np.asarray(out.global_path), color=global_path_color)
    else:
        vis["global_path"].delete()
    if getattr(out, "relative_pose", None) is not None:
        draw_relative_pose(vis["relative_pose"], np.asarray(out.relative_pose), color=relative_pose_color)
    else:
        vis["relative_pose"].delete()


def _colors(pts: np.ndarray, color: int) -> np.ndarray:
    rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], np.float32) / 255.0
    return np.repeat(rgb[:, None], pts.shape[1], axis=1)
