"""Shortest paths on the occupancy grid and an expert that drives them.

World frame (x east, y north, metres; yaw CCW radians) unless a docstring says *robot frame* (x forward,
y left, at the given pose).

:class:`Planner` inflates the occupancy grid by the robot's radius plus a safety margin, runs Dijkstra
(8-connected) from the goal, follows the distance field downhill from any start and shortens the result by
line-of-sight "string pulling". The length of that smoothed path is the *geodesic distance* used by SPL and
by the difficulty bins of the benchmark.

With ``clearance_weight`` > 0 (data generation only, ``pignav-demo datagen|onpolicy --clearance-weight``), the paths
keep away from obstacles where there is room: Dijkstra runs on a cost that grows as a cell's clearance beyond
the margin falls below ``preferred_clearance``, and string pulling never cuts closer to an obstacle than the
path it shortens (or than ``preferred_clearance``). A plain string-pulled path grazes every corner and door
frame at exactly the margin; one that goes through the middle of a doorway leaves a learned policy room for
error. The benchmark's planner (the default, weight 0) is unchanged, and :meth:`Planner.distance_field` is
always the plain metric one (difficulty bins, task sampling).

:class:`Expert` turns the path into the next N waypoints ``(x, y, yaw)`` in the robot frame, spaced by
``spacing`` metres along the path, from ANY free pose (also off the path, e.g. for DAgger-style relabelling).
"""

from __future__ import annotations

import heapq
import math
from collections import OrderedDict

import cv2
import numpy as np

from .scene import PLAN_MARGIN, ROBOT_RADIUS, OccupancyGrid


class PlanningError(ValueError):
    """No path exists, or a start/goal is not in free space."""


_NEIGHBOURS = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
               (-1, -1, math.sqrt(2)), (-1, 1, math.sqrt(2)), (1, -1, math.sqrt(2)), (1, 1, math.sqrt(2))]


def _dijkstra(free: np.ndarray, src: tuple[int, int], cost: np.ndarray | None = None) -> np.ndarray:
    """Octile path length in cells from ``src`` to every cell of the ``free`` mask (inf elsewhere).

    ``cost``: optional (H, W) per-cell multiplier >= 1; an edge costs its length times the mean of its two
    cells' costs.
    """
    h, w = free.shape
    fl = free.ravel().tolist()
    cl = None if cost is None else cost.ravel().tolist()
    dist = [math.inf] * (h * w)
    s = src[0] * w + src[1]
    dist[s] = 0.0
    pq = [(0.0, s)]
    pop, push = heapq.heappop, heapq.heappush
    while pq:
        dv, v = pop(pq)
        if dv > dist[v]:
            continue
        r, c = divmod(v, w)
        for dr, dc, wt in _NEIGHBOURS:
            rr, cc = r + dr, c + dc
            if 0 <= rr < h and 0 <= cc < w:
                u = rr * w + cc
                if fl[u]:
                    nd = dv + (wt if cl is None else wt * 0.5 * (cl[v] + cl[u]))
                    if nd < dist[u]:
                        dist[u] = nd
                        push(pq, (nd, u))
    return np.asarray(dist, np.float64).reshape(h, w)


def path_length(points: np.ndarray) -> float:
    """Length in metres of a polyline (N, 2+)."""
    pts = np.asarray(points, float)[:, :2]
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0


def resample(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points (len(s), 2) at arc lengths ``s`` (metres, clamped to the path) along a polyline (N, 2)."""
    pts = np.asarray(points, float)[:, :2]
    if len(pts) == 1:
        return np.repeat(pts, len(s), 0)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.clip(np.asarray(s, float), 0.0, cum[-1])
    return np.stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])], 1)


def check_clearance_options(clearance_weight, preferred_clearance) -> None:
    """Raise ValueError unless 0 <= clearance_weight <= 100 and 0 < preferred_clearance <= 2 (numbers)."""

    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if not (number(clearance_weight) and 0 <= clearance_weight <= 100):
        raise ValueError(f"clearance_weight must be a number in [0, 100] (0: shortest paths), got {clearance_weight!r}")
    if not (number(preferred_clearance) and 0 < preferred_clearance <= 2):
        raise ValueError(f"preferred_clearance must be in (0, 2] metres, got {preferred_clearance!r}")


def _cached(cache: OrderedDict, key, size: int, compute):
    """``cache[key]``, computed on a miss; least recently used entries beyond ``size`` are dropped."""
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = cache[key] = compute()
    if len(cache) > size:
        cache.popitem(last=False)
    return value


class Planner:
    """Shortest paths for the robot on an occupancy grid.

    Args:
        grid: the scene's occupancy grid.
        robot_radius: metres; poses whose clearance is larger are collision-free for the robot.
        margin: extra metres of clearance the planned paths keep.
        cache_size: distance fields (one per goal cell) kept in memory.
        clearance_weight: 0 (default): shortest paths. > 0: a cell whose clearance beyond the margin is
            ``e`` < ``preferred_clearance`` costs ``1 + clearance_weight * (1 - e / preferred_clearance)**2``
            times its length, and string pulling keeps the clearance (see the module docstring).
        preferred_clearance: metres beyond the margin that a clearance-keeping path tries to keep.
    """

    def __init__(self, grid: OccupancyGrid, *, robot_radius: float = ROBOT_RADIUS, margin: float = PLAN_MARGIN,
                 cache_size: int = 8, clearance_weight: float = 0.0, preferred_clearance: float = 0.3) -> None:
        check_clearance_options(clearance_weight, preferred_clearance)
        self.grid = grid
        self.robot_radius = robot_radius
        self.margin = margin
        self.clearance_weight = float(clearance_weight)
        self.preferred_clearance = float(preferred_clearance)
        self.robot_free = grid.clearance > robot_radius
        plan_free = grid.clearance > robot_radius + margin
        n, labels = cv2.connectedComponents(plan_free.astype(np.uint8), connectivity=8)
        if n < 2:
            raise PlanningError("the scene has no free space large enough for the robot")
        sizes = np.bincount(labels.ravel())[1:]
        #: (H, W) bool: cells of the largest connected free region with the safety margin (where
        #: episodes and trajectories start and end).
        self.free = labels == (1 + int(np.argmax(sizes)))
        self._cache: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()
        self._cost_cache: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()
        self._cache_size = cache_size
        self._cost = None
        if self.clearance_weight > 0:
            extra = np.clip(grid.clearance - (robot_radius + margin), 0.0, None) / self.preferred_clearance
            self._cost = 1.0 + self.clearance_weight * np.clip(1.0 - extra, 0.0, 1.0) ** 2
        rows, cols = np.nonzero(self.free)
        self._free_cells = np.stack([rows, cols], 1)

    # ------------------------------------------------------------------------------------------ cells
    def _cell(self, x: float, y: float) -> tuple[int, int]:
        r, c = self.grid.world_to_cell(x, y)
        return int(r), int(c)

    def snap(self, x: float, y: float, *, max_dist: float = 1.5) -> tuple[int, int]:
        """The planning cell (row, col) nearest to (x, y) metres that lies in :attr:`free`.

        Raises:
            PlanningError: if none is within ``max_dist`` metres.
        """
        r, c = self._cell(x, y)
        h, w = self.free.shape
        if 0 <= r < h and 0 <= c < w and self.free[r, c]:
            return r, c
        d2 = (self._free_cells[:, 0] - r) ** 2 + (self._free_cells[:, 1] - c) ** 2
        k = int(np.argmin(d2))
        if math.sqrt(d2[k]) * self.grid.resolution > max_dist:
            raise PlanningError(f"({x:.2f}, {y:.2f}) m is not near the free space of the map")
        return int(self._free_cells[k, 0]), int(self._free_cells[k, 1])

    def is_plannable(self, x: float, y: float) -> bool:
        """Is (x, y) metres inside the connected free space with the safety margin?"""
        r, c = self._cell(x, y)
        h, w = self.free.shape
        return bool(0 <= r < h and 0 <= c < w and self.free[r, c])

    def sample_free(self, rng: np.random.Generator) -> np.ndarray:
        """A uniformly random point (2,) metres in :attr:`free` (cell centre plus sub-cell jitter)."""
        r, c = self._free_cells[int(rng.integers(len(self._free_cells)))]
        x, y = self.grid.cell_to_world(r, c)
        j = self.grid.resolution * 0.45
        return np.array([float(x) + rng.uniform(-j, j), float(y) + rng.uniform(-j, j)])

    def distance_field(self, goal_xy) -> np.ndarray:
        """(H, W) grid of octile path lengths in metres to the goal (inf where unreachable); cached."""
        key = self.snap(*goal_xy)
        return _cached(self._cache, key, self._cache_size,
                       lambda: _dijkstra(self.free, key) * self.grid.resolution)

    def _descent_field(self, goal_xy) -> np.ndarray:
        """The field paths descend: :meth:`distance_field`, or with a clearance cost its cost-weighted twin."""
        if self._cost is None:
            return self.distance_field(goal_xy)
        key = self.snap(*goal_xy)
        return _cached(self._cost_cache, key, self._cache_size,
                       lambda: _dijkstra(self.free, key, self._cost) * self.grid.resolution)

    # ------------------------------------------------------------------------------------------ paths
    def _segment_cells(self, a, b):
        d = math.hypot(b[0] - a[0], b[1] - a[1])
        n = max(2, int(d / (self.grid.resolution * 0.5)) + 1)
        t = np.linspace(0.0, 1.0, n)
        r, c = self.grid.world_to_cell(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
        h, w = self.free.shape
        if (r < 0).any() or (c < 0).any() or (r >= h).any() or (c >= w).any():
            return None
        return r, c

    def _los(self, a, b, mask: np.ndarray) -> bool:
        rc = self._segment_cells(a, b)
        return rc is not None and bool(mask[rc].all())

    def _min_clearance(self, a, b) -> float:
        rc = self._segment_cells(a, b)
        return 0.0 if rc is None else float(self.grid.clearance[rc].min())

    def shortest_path(self, start_xy, goal_xy) -> np.ndarray:
        """Smoothed shortest path (N, 2) metres from ``start_xy`` to ``goal_xy`` (both included).

        The start may be anywhere the robot fits (also closer to obstacles than the margin); the path first
        goes to the nearest cell of the planning space.

        Raises:
            PlanningError: if the start or the goal is not near the free space, or they are disconnected.
        """
        start = np.asarray(start_xy, float)[:2]
        goal = np.asarray(goal_xy, float)[:2]
        field = self._descent_field(goal)
        r, c = self.snap(*start)
        if not np.isfinite(field[r, c]):
            raise PlanningError(f"no path from {start.round(2).tolist()} to {goal.round(2).tolist()}")
        cells = [(r, c)]
        h, w = field.shape
        gr, gc = self.snap(*goal)
        while (r, c) != (gr, gc):
            best, nxt = field[r, c], None
            for dr, dc, _ in _NEIGHBOURS:
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and field[rr, cc] < best:
                    best, nxt = field[rr, cc], (rr, cc)
            if nxt is None:  # cannot happen on a Dijkstra field, but never loop forever
                break
            r, c = nxt
            cells.append(nxt)
        rc = np.asarray(cells)
        xs, ys = self.grid.cell_to_world(rc[:, 0], rc[:, 1])
        pts = np.concatenate([start[None], np.stack([xs, ys], 1), goal[None]], 0)
        return self._string_pull(pts)

    def _string_pull(self, pts: np.ndarray) -> np.ndarray:
        # Segments are checked on the margin space; a start (goal) outside it connects straight to the
        # nearest planning cell, checked only against the robot's own radius.
        # With a clearance cost, a shortcut must also keep the clearance of the stretch it replaces (capped
        # at the preferred clearance): the cost-weighted descent found a path through the middle of a door,
        # and pulling the string tight would bring it back to the frame.
        start_out = not self.is_plannable(*pts[0])
        goal_out = not self.is_plannable(*pts[-1])
        keep = self._cost is not None
        cap = self.robot_radius + self.margin + self.preferred_clearance
        out = [pts[0]]
        i, n = 0, len(pts)
        while i < n - 1:
            j = i + 1
            if not (i == 0 and start_out):
                need = min(cap, self._min_clearance(pts[i], pts[j])) if keep else 0.0
                while j + 1 < n:
                    if j + 1 == n - 1 and goal_out:
                        ok = self._los(pts[i], pts[j], self.free) and self._los(pts[j], pts[j + 1], self.robot_free)
                        if not ok or not self._los(pts[i], pts[j + 1], self.robot_free):
                            break
                    elif not self._los(pts[i], pts[j + 1], self.free):
                        break
                    elif keep:
                        need = min(need, self._min_clearance(pts[j], pts[j + 1]))
                        if self._min_clearance(pts[i], pts[j + 1]) < need - 0.5 * self.grid.resolution:
                            break
                    j += 1
            out.append(pts[j])
            i = j
        res = [out[0]]
        for q in out[1:]:
            if np.hypot(*(q - res[-1])) > 1e-6:
                res.append(q)
        return np.asarray(res)

    def geodesic_distance(self, start_xy, goal_xy) -> float:
        """Length in metres of :meth:`shortest_path` (inf if there is none)."""
        try:
            return path_length(self.shortest_path(start_xy, goal_xy))
        except PlanningError:
            return math.inf


class Expert:
    """Privileged expert: waypoints along the shortest path, from any pose.

    Args:
        planner: the scene's planner.
        spacing: metres between consecutive waypoints (``metric_waypoint_spacing``, 0.25 nominal).
        n_waypoints: how many waypoints :meth:`waypoints` returns.
    """

    def __init__(self, planner: Planner, *, spacing: float = 0.25, n_waypoints: int = 10) -> None:
        self.planner = planner
        self.spacing = spacing
        self.n_waypoints = n_waypoints

    def waypoints_world(self, pose, goal_xy, n: int | None = None) -> np.ndarray:
        """(n, 3) world-frame poses ``(x, y, yaw)`` every ``spacing`` metres along the path from ``pose``
        to ``goal_xy``; they stop at the goal (repeated). Yaw follows the path's direction."""
        n = self.n_waypoints if n is None else n
        pose = np.asarray(pose, float)
        path = self.planner.shortest_path(pose[:2], goal_xy)
        total = path_length(path)
        s = np.arange(0, n + 2) * self.spacing  # one extra on each side for central differences
        pts = resample(path, s)
        yaws = np.empty(n + 2)
        for k in range(n + 2):
            a, b = pts[max(k - 1, 0)], pts[min(k + 1, n + 1)]
            d = b - a
            if np.hypot(*d) < 1e-6:  # at the goal: keep the last heading
                yaws[k] = yaws[k - 1] if k > 0 else pose[2]
            else:
                yaws[k] = math.atan2(d[1], d[0])
        if total < 1e-6:
            yaws[:] = pose[2]
        return np.concatenate([pts[1:n + 1], yaws[1:n + 1, None]], 1)

    def waypoints(self, pose, goal_xy, n: int | None = None) -> np.ndarray:
        """(n, 3) float32 ``(x, y, yaw)`` in the ROBOT frame at ``pose`` (x forward, y left, metres, radians):
        the same format as ``StepOutput.waypoints``."""
        return world_to_robot(pose, self.waypoints_world(pose, goal_xy, n)).astype(np.float32)


def world_to_robot(pose, points: np.ndarray) -> np.ndarray:
    """World-frame poses (N, 3) or points (N, 2) -> the robot frame at ``pose = (x, y, yaw)``."""
    x, y, yaw = (float(v) for v in pose)
    pts = np.asarray(points, float)
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = pts[:, 0] - x, pts[:, 1] - y
    out = np.stack([c * dx + s * dy, -s * dx + c * dy], 1)
    if pts.shape[1] >= 3:
        out = np.concatenate([out, ((pts[:, 2] - yaw + np.pi) % (2 * np.pi) - np.pi)[:, None]], 1)
    return out


def robot_to_world(pose, points: np.ndarray) -> np.ndarray:
    """Robot-frame poses (N, 3) or points (N, 2) at ``pose`` -> the world frame (inverse of world_to_robot)."""
    x, y, yaw = (float(v) for v in pose)
    pts = np.asarray(points, float)
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.stack([x + c * pts[:, 0] - s * pts[:, 1], y + s * pts[:, 0] + c * pts[:, 1]], 1)
    if pts.shape[1] >= 3:
        out = np.concatenate([out, ((pts[:, 2] + yaw + np.pi) % (2 * np.pi) - np.pi)[:, None]], 1)
    return out
