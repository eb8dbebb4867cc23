"""Click on the floor -> a goal pose: the click ray from the browser meets the floor plane z = 0.

viser reports a scene click as a ray (the viewing camera's position and the direction through the clicked
pixel, world frame), not as a hit point. :func:`goal_from_click` intersects that ray with the floor and with
the scene's obstacle boxes: a click whose ray meets a wall or a piece of furniture before the floor, that
lands outside the apartment, or that lands where the robot does not fit is refused with a message for the
user. The goal yaw faces along the click ray (projected onto the floor), so the goal image looks the way the
user was looking.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .scene import SceneDescription


@dataclass(frozen=True)
class GoalPick:
    """An accepted click: ``pose = (x, y, yaw)`` world frame, metres / radians."""

    pose: tuple[float, float, float]


@dataclass(frozen=True)
class GoalRefusal:
    """A refused click and why, in words for the page."""

    message: str
    point: tuple[float, float] | None = None


def floor_hit(origin, direction, z: float = 0.0) -> np.ndarray | None:
    """Point (x, y) where the ray ``origin + t * direction`` (t > 0) meets the plane at height ``z``,
    or ``None`` when it does not go down to it."""
    o, d = np.asarray(origin, float), np.asarray(direction, float)
    if d[2] >= -1e-9 or o[2] <= z:
        return None
    t = (z - o[2]) / d[2]
    return (o + t * d)[:2]


def ray_box_t(origin, direction, center, size) -> float | None:
    """Smallest t >= 0 at which the ray enters the axis-aligned box (slab method), or ``None``."""
    o, d = np.asarray(origin, float), np.asarray(direction, float)
    lo = np.asarray(center, float) - np.asarray(size, float) / 2
    hi = lo + np.asarray(size, float)
    t0, t1 = 0.0, math.inf
    for k in range(3):
        if abs(d[k]) < 1e-12:
            if not lo[k] <= o[k] <= hi[k]:
                return None
            continue
        a, b = (lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
        if t0 > t1:
            return None
    return t0


def goal_from_click(origin, direction, desc: SceneDescription,
                    is_goal_free: Callable[[float, float], bool]) -> GoalPick | GoalRefusal:
    """Turn a click ray into a goal, or explain why not.

    Args:
        origin: (3,) ray origin (the browser camera), world frame, metres.
        direction: (3,) ray direction, world frame (need not be normalised).
        desc: the scene (its obstacle boxes are what the user sees as walls and furniture).
        is_goal_free: whether the robot can stand (and navigate to) a floor point (x, y).
    """
    d = np.asarray(direction, float)
    if not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
        return GoalRefusal("That click had no direction; click on the floor.")
    d = d / np.linalg.norm(d)
    hit = floor_hit(origin, d)
    if hit is None:
        return GoalRefusal("That click does not point at the floor; click on the floor inside the apartment.")
    t_floor = float((0.0 - float(np.asarray(origin, float)[2])) / d[2])
    blocking = [(t, b) for b in desc.boxes if b.obstacle and (t := ray_box_t(origin, d, b.center, b.size)) is not None]
    if blocking:
        t, box = min(blocking, key=lambda tb: tb[0])
        if t < t_floor - 1e-6:
            what = "a wall" if box.name == "wall" else f"furniture ({box.name})" if box.name else "an obstacle"
            return GoalRefusal(f"That click hit {what}, not the floor; click on free floor.", (float(hit[0]),
                                                                                          float(hit[1])))
    x, y = float(hit[0]), float(hit[1])
    if desc.room_at(x, y) is None:
        return GoalRefusal(f"({x:.2f}, {y:.2f}) m is outside the apartment; click on the floor inside it.", (x, y))
    if not is_goal_free(x, y):
        return GoalRefusal(f"The robot does not fit at ({x:.2f}, {y:.2f}) m (too close to a wall or furniture, or "
                           "cut off from the rest of the floor); click on open floor.", (x, y))
    yaw = math.atan2(d[1], d[0]) if math.hypot(d[0], d[1]) > 1e-6 else 0.0
    return GoalPick((x, y, yaw))
