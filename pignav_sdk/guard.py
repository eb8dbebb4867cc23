"""`Guard`: a safety layer between the policy's velocity command and the base driver.

Two jobs, both optional inputs of `Guard.filter`:

1. **Collision zones** (as Nav2's collision monitor): obstacle points from a depth image (forward camera,
   90 degree horizontal field of view by default) and/or a planar range scan are tested against a *stop*
   zone and a larger *slow-down* zone: polygons in the robot frame around the footprint, on the side the
   robot is driving to. At least `min_points` points in the stop zone zero the linear speed; in the
   slow-down zone the linear speed is scaled by `slowdown_ratio`. Turning in place is not blocked, so the
   policy can still turn away from an obstacle; with `stop_turn_speed` > 0 a stop that the policy does not
   turn out of itself turns toward the more open side (a robot pressed against a wall beside it may not see
   that wall in its camera, and would otherwise repeat the same blocked command).
2. **Recovery** when the robot makes no progress for `stuck_time` seconds although the policy asks it to
   move (judged from the odometry pose, or else from a progress signal such as the navigator's remaining
   distance): back up, rotate, then hand back to the policy; give up after `max_recoveries` tries in a row.

RGB-only robots (no depth, no scan) still get the recovery; with no pose and no progress signal either,
the guard passes commands through. Frames: robot frame x forward, y left, z up; metres, seconds, radians::

    guard = Guard(GuardConfig(front=0.37, rear=0.37, half_width=0.37, camera_x=0.2, camera_height=0.55))
    cmd = guard.filter(controller.command(out), depth=depth_m, pose=odom_pose)
    print(guard.state.mode, guard.state.reason)
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .control import VelocityCommand
from .errors import ConfigError, InvalidInputError

MODES = ("drive", "slow", "stop", "steer", "backup", "rotate", "failed")


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _as_float(value: Any) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


@dataclass(frozen=True)
class RangeScan:
    """A planar range scan (e.g. a 2D lidar) in the robot frame.

    Attributes:
        angles: (K,) beam angles, radians, 0 = forward (x), counter-clockwise positive.
        ranges: (K,) metres from the scanner; NaN, Inf and values outside [`range_min`, `range_max`) mean
            no return and are ignored (a scanner that reports `range_max` for "nothing hit" is handled).
        origin: ``(x, y)`` of the scanner in the robot frame, metres.
    """

    angles: Any
    ranges: Any
    range_min: float = 0.0
    range_max: float = math.inf
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        angles = np.asarray(self.angles, dtype=np.float64).reshape(-1)
        ranges = np.asarray(self.ranges, dtype=np.float64).reshape(-1)
        if angles.shape != ranges.shape:
            raise InvalidInputError(
                f"RangeScan: angles and ranges must have the same length, got {angles.shape[0]} angles and "
                f"{ranges.shape[0]} ranges"
            )
        if not (_number(self.range_min) and self.range_min >= 0) or not self.range_max > self.range_min:
            raise InvalidInputError(
                f"RangeScan: need 0 <= range_min < range_max, got {self.range_min}, {self.range_max}"
            )
        object.__setattr__(self, "angles", angles)
        object.__setattr__(self, "ranges", ranges)

    def points(self) -> np.ndarray:
        """(M, 2) obstacle points ``(x, y)`` in the robot frame, metres (valid returns only)."""
        r = self.ranges
        ok = np.isfinite(r) & (r >= self.range_min) & (r < self.range_max)
        r, a = r[ok], self.angles[ok]
        return np.stack([self.origin[0] + r * np.cos(a), self.origin[1] + r * np.sin(a)], axis=1)


@dataclass(frozen=True)
class GuardConfig:
    """Footprint, zones, depth camera and recovery settings. Metres, seconds, radians; robot frame.

    Footprint and zones:
        front, rear, half_width: the footprint rectangle: x in [-rear, front], |y| <= half_width.
        stop_margin: the stop zone reaches this far beyond the footprint in the direction of travel...
        slowdown_margin: ... the slow-down zone this far (>= `stop_margin`).
        side_margin: both zones are this much wider than the footprint on each side.
        slowdown_ratio: linear speed scale in the slow-down zone, in (0, 1].
        min_points: points a zone must hold to count as occupied (robustness to noise).
        stop_turn_speed: at a stop, when the policy turns slower than this (rad/s), turn at this rate toward
            the side with fewer / farther obstacle points instead (0, the default: keep the policy's turn, as
            Nav2's collision monitor does).
        steer_angle: at a stop, look for the heading nearest the command's, at most this far off (radians,
            in steps of `steer_step`), whose stop zone is clear, and drive slowly toward it (mode
            ``"steer"``: speed x `steer_ratio`, turning by the offset over `steer_time` seconds) instead of
            stopping: a robot a little off the middle of a doorway goes through it rather than stopping at
            the jamb (0, the default: never steer, as Nav2's collision monitor does). Only with a range
            `scan`: a forward depth camera does not see the near side of a turned zone, so with depth alone
            the guard stops.
        steer_step, steer_time: see `steer_angle` (radians; seconds).
        steer_ratio: linear speed scale while steering, in (0, 1] (None, the default: `slowdown_ratio`).
        stop_polygon, slowdown_polygon: custom zones for forward motion, ``((x, y), ...)`` in the robot frame
            (at least 3 vertices); mirrored (x -> -x) for reverse motion. They replace the rectangles.
    Depth camera (depth = metres along the optical axis, the usual depth-camera convention):
        hfov: horizontal field of view, radians (pixels are square, the principal point at the centre).
        camera_x, camera_y, camera_height: optical centre in the robot frame (looking along +x, level).
        min_obstacle_height, max_obstacle_height: points outside this height band (floor, ceiling) are
            not obstacles.
        depth_min, depth_max: valid depth range; depth_stride: use every n-th row and column.
    Progress and recovery:
        stuck_time: seconds without `min_progress` metres of progress (while the policy asks to move)
            before a recovery starts.
        min_command_linear, min_command_angular: the policy "asks to move" when |v| or |w| reaches these.
        backup_distance, backup_speed: first back up this far at this speed (m, m/s).
        rotate_angle, rotate_speed: then rotate this much at this rate (rad, rad/s), toward the more open
            side when there are obstacle points, else alternately left and right.
        max_recoveries: recoveries in a row (without progress in between) before the guard gives up
            (mode ``"failed"``: zero commands until `Guard.reset`).
    """

    front: float = 0.3
    rear: float = 0.3
    half_width: float = 0.3
    stop_margin: float = 0.15
    slowdown_margin: float = 0.6
    side_margin: float = 0.05
    slowdown_ratio: float = 0.3
    min_points: int = 3
    stop_turn_speed: float = 0.0
    steer_angle: float = 0.0
    steer_step: float = math.pi / 12
    steer_time: float = 0.5
    steer_ratio: float | None = None
    stop_polygon: tuple[tuple[float, float], ...] | None = None
    slowdown_polygon: tuple[tuple[float, float], ...] | None = None
    hfov: float = math.pi / 2
    camera_x: float = 0.0
    camera_y: float = 0.0
    camera_height: float = 0.5
    min_obstacle_height: float = 0.05
    max_obstacle_height: float = 2.0
    depth_min: float = 0.05
    depth_max: float = 10.0
    depth_stride: int = 2
    stuck_time: float = 5.0
    min_progress: float = 0.1
    min_command_linear: float = 0.02
    min_command_angular: float = 0.1
    backup_distance: float = 0.3
    backup_speed: float = 0.1
    rotate_angle: float = math.pi / 2
    rotate_speed: float = 0.6
    max_recoveries: int = 3

    def __post_init__(self) -> None:
        positive = (
            "front",
            "rear",
            "half_width",
            "stop_margin",
            "slowdown_margin",
            "depth_max",
            "stuck_time",
            "min_progress",
            "backup_speed",
            "rotate_speed",
            "rotate_angle",
            "steer_step",
            "steer_time",
        )
        non_negative = (
            "side_margin",
            "depth_min",
            "min_command_linear",
            "min_command_angular",
            "backup_distance",
            "stop_turn_speed",
            "steer_angle",
        )
        for name in positive:
            if not (_number(getattr(self, name)) and getattr(self, name) > 0):
                raise ConfigError(f"{name} must be a number > 0, got {getattr(self, name)!r}")
        for name in non_negative:
            if not (_number(getattr(self, name)) and getattr(self, name) >= 0):
                raise ConfigError(f"{name} must be a number >= 0, got {getattr(self, name)!r}")
        for name in ("camera_x", "camera_y", "camera_height", "min_obstacle_height", "max_obstacle_height"):
            if not _number(getattr(self, name)):
                raise ConfigError(f"{name} must be a finite number (metres), got {getattr(self, name)!r}")
        if self.slowdown_margin < self.stop_margin:
            raise ConfigError(
                f"slowdown_margin ({self.slowdown_margin} m) must be >= stop_margin "
                f"({self.stop_margin} m): the slow-down zone contains the stop zone"
            )
        if not (_number(self.slowdown_ratio) and 0 < self.slowdown_ratio <= 1):
            raise ConfigError(f"slowdown_ratio must be in (0, 1], got {self.slowdown_ratio!r}")
        if self.steer_ratio is not None and not (_number(self.steer_ratio) and 0 < self.steer_ratio <= 1):
            raise ConfigError(f"steer_ratio must be None or in (0, 1], got {self.steer_ratio!r}")
        if not self.max_obstacle_height > self.min_obstacle_height:
            raise ConfigError(
                f"max_obstacle_height ({self.max_obstacle_height}) must be > min_obstacle_height "
                f"({self.min_obstacle_height})"
            )
        if not self.depth_max > self.depth_min:
            raise ConfigError(f"depth_max ({self.depth_max}) must be > depth_min ({self.depth_min})")
        if self.steer_angle >= math.pi / 2:
            raise ConfigError(f"steer_angle must be < pi/2 radians (90 degrees), got {self.steer_angle!r}")
        if not (_number(self.hfov) and 0 < self.hfov < math.pi):
            raise ConfigError(f"hfov must be in (0, pi) radians, got {self.hfov!r} (90 degrees = math.pi / 2)")
        for name in ("min_points", "depth_stride", "max_recoveries"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
        for name in ("stop_polygon", "slowdown_polygon"):
            poly = getattr(self, name)
            if poly is None:
                continue
            arr = np.asarray(poly, dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3 or not np.isfinite(arr).all():
                raise ConfigError(
                    f"{name} must be None or >= 3 finite (x, y) vertices in the robot frame, got {poly!r}"
                )
            object.__setattr__(self, name, tuple(tuple(float(v) for v in p) for p in arr))

    def zones(self, direction: int) -> tuple[np.ndarray, np.ndarray]:
        """(stop polygon, slow-down polygon), (K, 2) robot frame, for driving forward (+1) or backward (-1)."""
        w = self.half_width + self.side_margin
        polys = []
        for custom, margin in ((self.stop_polygon, self.stop_margin), (self.slowdown_polygon, self.slowdown_margin)):
            if custom is not None:
                poly = np.asarray(custom, dtype=np.float64)
                poly = poly if direction > 0 else poly * np.array([-1.0, 1.0])
            else:
                reach = (self.front if direction > 0 else self.rear) + margin
                x = reach * direction
                poly = np.array([[0.0, -w], [x, -w], [x, w], [0.0, w]])
            polys.append(poly)
        return polys[0], polys[1]


def depth_to_points(depth: Any, config: GuardConfig) -> np.ndarray:
    """Depth image (H x W metres along the optical axis) -> (M, 2) obstacle points ``(x, y)``, robot frame.

    Invalid depths (0, NaN, Inf, outside [depth_min, depth_max]) and points outside the obstacle height
    band are dropped.
    """
    d = np.asarray(depth, dtype=np.float32)
    if d.ndim == 3 and d.shape[2] == 1:
        d = d[..., 0]
    if d.ndim != 2 or min(d.shape) < 1:
        raise InvalidInputError(
            f"depth must be an H x W array of metres along the camera's optical axis, got shape {d.shape}"
        )
    H, W = d.shape
    s = config.depth_stride
    fx = (W / 2.0) / math.tan(config.hfov / 2.0)
    v, u = np.mgrid[0:H:s, 0:W:s]
    z = d[::s, ::s]
    right = (u - (W - 1) / 2.0) / fx * z
    down = (v - (H - 1) / 2.0) / fx * z
    height = config.camera_height - down
    with np.errstate(invalid="ignore"):
        ok = (
            np.isfinite(z)
            & (z >= config.depth_min)
            & (z <= config.depth_max)
            & (height >= config.min_obstacle_height)
            & (height <= config.max_obstacle_height)
        )
    return np.stack([config.camera_x + z[ok], config.camera_y - right[ok]], axis=1).astype(np.float64)


def _in_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(M,) bool: points inside the polygon (even-odd rule)."""
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    x, y = points[:, :1], points[:, 1:]
    x1, y1 = poly[None, :, 0], poly[None, :, 1]
    x2, y2 = np.roll(poly[:, 0], -1)[None], np.roll(poly[:, 1], -1)[None]
    crosses = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    return ((crosses & (x < x_at)).sum(axis=1) % 2) == 1


@dataclass(frozen=True)
class GuardState:
    """What the guard did at its last `filter` call.

    Attributes:
        mode: ``"drive"`` (passed through), ``"slow"``, ``"stop"`` (linear speed zeroed), ``"steer"`` (slowed
            and turned toward a clear heading, see `GuardConfig.steer_angle`), ``"backup"`` /
            ``"rotate"`` (recovery running), ``"failed"`` (gave up; zero commands until `Guard.reset`).
        reason: one sentence saying why.
        command_in, command_out: the policy's command and the one sent on.
        obstacle_distance: metres from the footprint's edge to the nearest obstacle point in the zone's
            corridor on the side of travel (forward when not reversing); None without depth/scan points.
        points_in_stop, points_in_slowdown: obstacle points in each zone.
        recoveries: recoveries started since the last progress.
        stuck: a recovery started at this call.
        steer: in mode ``"steer"``, the clear heading's offset from the command's direction of travel
            (radians, counter-clockwise positive); else None.
    """

    mode: str
    reason: str
    command_in: VelocityCommand
    command_out: VelocityCommand
    obstacle_distance: float | None = None
    points_in_stop: int = 0
    points_in_slowdown: int = 0
    recoveries: int = 0
    stuck: bool = False
    steer: float | None = None

    @property
    def linear_scale(self) -> float | None:
        """command_out.linear / command_in.linear outside recoveries (1 drive, `slowdown_ratio` slow, `steer_ratio`
        steer, 0 stop); None during a recovery or after giving up. For loops that move by a step length instead of
        a velocity (in mode ``"steer"`` such a loop also turns its step by `steer`)."""
        if self.mode not in ("drive", "slow", "stop", "steer"):
            return None
        if self.command_in.linear == 0:
            return 1.0
        return self.command_out.linear / self.command_in.linear


@dataclass
class _Sample:
    t: float
    xy: tuple[float, float] | None
    remaining: float | None
    asked: bool


@dataclass
class _Recovery:
    phase: str  # "backup" | "rotate"
    started: float
    start_pose: np.ndarray | None
    turn: float = 1.0  # +1 left, -1 right
    turned: float = 0.0
    last_yaw: float | None = None
    notes: list[str] = field(default_factory=list)


class Guard:
    """Shortens or stops commands that would drive into obstacles, and recovers when the robot is stuck.

    Args:
        config: `GuardConfig`.
        clock: time source in seconds (``time.monotonic``); `filter` also takes ``now=`` explicitly.

    Call `filter` once per control step with whatever sensing is available. `state` tells what it did.
    """

    def __init__(self, config: GuardConfig | None = None, *, clock=time.monotonic) -> None:
        self.config = config if config is not None else GuardConfig()
        if not isinstance(self.config, GuardConfig):
            raise ConfigError(f"config must be a GuardConfig, got {type(self.config).__name__}")
        self._clock = clock
        self.reset()

    def reset(self) -> None:
        """Forget the progress history and any recovery (call at the start of an episode)."""
        self.state: GuardState | None = None
        self.recoveries = 0
        self._history: deque[_Sample] = deque()
        self._recovery: _Recovery | None = None
        self._failed = False
        self._scan_given = False

    @property
    def recovering(self) -> bool:
        """A recovery behaviour (back up / rotate) is running: the policy's commands are being overridden."""
        return self._recovery is not None

    def filter(
        self,
        command: VelocityCommand,
        *,
        depth: Any = None,
        scan: RangeScan | None = None,
        pose: Any = None,
        remaining: float | None = None,
        now: float | None = None,
    ) -> VelocityCommand:
        """The command to send: `command` itself, slowed, stopped, or a recovery command.

        Args:
            command: the policy's `VelocityCommand` (m/s, rad/s).
            depth: H x W depth image, metres along the forward camera's optical axis (optional).
            scan: a `RangeScan` (optional).
            pose: ``(x m, y m, yaw rad)`` odometry in any fixed frame, for progress and recoveries (optional).
            remaining: a progress signal when there is no pose: metres still to go (e.g. the navigator's
                ``out.distance``); progress is its decrease (optional).
            now: time in seconds (default: the guard's clock).
        """
        if not isinstance(command, VelocityCommand):
            raise InvalidInputError(f"command must be a VelocityCommand, got {type(command).__name__}")
        cfg = self.config
        now = self._clock() if now is None else float(now)
        pose_arr = None
        if pose is not None:
            pose_arr = np.array(pose, dtype=np.float64).reshape(-1)  # a copy: callers may update theirs in place
            if pose_arr.shape != (3,) or not np.isfinite(pose_arr).all():
                raise InvalidInputError(f"pose must be 3 finite numbers (x m, y m, yaw rad), got {pose!r}")
        if remaining is not None and not _number(_as_float(remaining)):
            raise InvalidInputError(f"remaining must be a finite number of metres or None, got {remaining!r}")

        parts = []
        if depth is not None:
            parts.append(depth_to_points(depth, cfg))
        if scan is not None:
            if not isinstance(scan, RangeScan):
                raise InvalidInputError(f"scan must be a RangeScan(angles=..., ranges=...), got {type(scan).__name__}")
            parts.append(scan.points())
        points = np.concatenate(parts) if parts else None
        self._scan_given = scan is not None  # steering needs a scan's view around the robot

        if self._failed:
            out = VelocityCommand(0.0, 0.0, command.stamp)
            reason = f"gave up after {self.recoveries} recoveries without progress; call reset() to drive again"
            return self._done("failed", reason, command, out, points)

        if self._recovery is None:
            self._record(now, pose_arr, remaining, command)
            stuck = self._stuck(now)
            if stuck is not None:
                self._history.clear()
                if self.recoveries >= cfg.max_recoveries:
                    self._failed = True
                    out = VelocityCommand(0.0, 0.0, command.stamp)
                    reason = f"{stuck}; gave up after {self.recoveries} recoveries without progress"
                    return self._done("failed", reason, command, out, points, stuck=True)
                self.recoveries += 1
                turn = self._open_side(points) or (1.0 if self.recoveries % 2 else -1.0)
                self._recovery = _Recovery("backup", now, pose_arr, turn=turn, notes=[stuck])
                return self._recover(command, now, pose_arr, points, stuck=True)
            return self._collision_filter(command, points)
        return self._recover(command, now, pose_arr, points)

    # -- collision zones ------------------------------------------------------------------------

    def _collision_filter(self, command: VelocityCommand, points: np.ndarray | None) -> VelocityCommand:
        cfg = self.config
        if points is None:
            return self._done("drive", "no depth or scan: passed through", command, command, None)
        direction = 1 if command.linear >= 0 else -1
        n_stop, n_slow = self._zone_counts(points, direction)
        if command.linear == 0:
            return self._done("drive", "turning in place is not blocked", command, command, points)
        if n_stop >= cfg.min_points:
            offset = self._clear_heading(points, direction) if self._scan_given else None
            if offset is not None:
                ratio = cfg.slowdown_ratio if cfg.steer_ratio is None else cfg.steer_ratio
                out = VelocityCommand(command.linear * ratio, offset / cfg.steer_time, command.stamp)
                reason = (
                    f"{n_stop} obstacle points in the stop zone; the heading {math.degrees(offset):+.0f} deg off is "
                    f"clear: steering there at speed x {ratio}"
                )
                return self._done("steer", reason, command, out, points, direction=direction, steer=offset)
            angular, turn = command.angular, ""
            if abs(angular) < cfg.stop_turn_speed:
                open_side = self._open_side(points)
                if open_side:
                    angular = open_side * cfg.stop_turn_speed
                    turn = f"; turning {'left' if open_side > 0 else 'right'}, the more open side"
            out = VelocityCommand(0.0, angular, command.stamp)
            side = "ahead" if direction > 0 else "behind"
            reason = f"{n_stop} obstacle points in the stop zone {side}{turn}"
            return self._done("stop", reason, command, out, points)
        if n_slow >= cfg.min_points:
            out = VelocityCommand(command.linear * cfg.slowdown_ratio, command.angular, command.stamp)
            reason = f"{n_slow} obstacle points in the slow-down zone: speed x {cfg.slowdown_ratio}"
            return self._done("slow", reason, command, out, points)
        return self._done("drive", "zones clear", command, command, points)

    def _clear_heading(self, points: np.ndarray, direction: int) -> float | None:
        """The smallest heading offset (within `steer_angle`, multiples of `steer_step`) whose stop zone holds
        fewer than `min_points` points; of two equal ones, the more open side's. None if none is clear."""
        cfg = self.config
        k_max = int(cfg.steer_angle / cfg.steer_step + 1e-9)
        if k_max < 1:
            return None
        stop, _ = cfg.zones(direction)
        first = self._open_side(points) or 1.0
        for k in range(1, k_max + 1):
            for sign in (first, -first):
                offset = sign * k * cfg.steer_step
                c, s = math.cos(offset), math.sin(offset)
                # The zone turned by `offset` = the points turned by -offset in the unturned zone.
                turned = points @ np.array([[c, -s], [s, c]])
                if int(_in_polygon(turned, stop).sum()) < cfg.min_points:
                    return offset
        return None

    def _zone_counts(self, points: np.ndarray, direction: int) -> tuple[int, int]:
        stop, slow = self.config.zones(direction)
        return int(_in_polygon(points, stop).sum()), int(_in_polygon(points, slow).sum())

    def _obstacle_distance(self, points: np.ndarray | None, direction: int) -> float | None:
        if points is None:
            return None
        cfg = self.config
        corridor = np.abs(points[:, 1]) <= cfg.half_width + cfg.side_margin
        ahead = points[corridor, 0] * direction
        edge = cfg.front if direction > 0 else cfg.rear
        ahead = ahead[ahead > 0]
        return float(max(ahead.min() - edge, 0.0)) if len(ahead) else math.inf

    def _open_side(self, points: np.ndarray | None) -> float:
        """+1 (left) or -1 (right): the side with fewer / farther obstacle points within 2 m; 0 if no evidence."""
        if points is None or len(points) == 0:
            return 0.0
        r = np.hypot(points[:, 0], points[:, 1])
        near = r < 2.0
        weight = 1.0 / np.maximum(r[near], 0.1)
        left, right = weight[points[near, 1] > 0].sum(), weight[points[near, 1] < 0].sum()
        if abs(left - right) < 1e-9:
            return 0.0
        return 1.0 if left < right else -1.0

    # -- progress and recovery ------------------------------------------------------------------

    def _record(self, now: float, pose: np.ndarray | None, remaining: float | None, command: VelocityCommand) -> None:
        cfg = self.config
        asked = abs(command.linear) >= max(cfg.min_command_linear, 1e-9) or abs(command.angular) >= max(
            cfg.min_command_angular, 1e-9
        )
        xy = None if pose is None else (float(pose[0]), float(pose[1]))
        self._history.append(_Sample(now, xy, None if remaining is None else _as_float(remaining), asked))
        while len(self._history) > 1 and self._history[1].t <= now - cfg.stuck_time:
            self._history.popleft()

    def _stuck(self, now: float) -> str | None:
        """A sentence if the robot has made no progress for `stuck_time` while asked to move, else None."""
        cfg = self.config
        h = self._history
        if len(h) < 2 or now - h[0].t < cfg.stuck_time:
            return None
        first, last = h[0], h[-1]
        if first.xy is not None and last.xy is not None:
            progress = math.hypot(last.xy[0] - first.xy[0], last.xy[1] - first.xy[1])
            what = "moved"
        elif first.remaining is not None and last.remaining is not None:
            progress = first.remaining - last.remaining
            what = "got closer by"
        else:
            return None
        if progress >= cfg.min_progress:
            self.recoveries = 0
            return None
        if sum(s.asked for s in h) < 0.5 * len(h):
            return None
        return f"no progress: {what} {progress:.2f} m in {now - first.t:.1f} s (min_progress {cfg.min_progress} m)"

    def _recover(
        self,
        command: VelocityCommand,
        now: float,
        pose: np.ndarray | None,
        points: np.ndarray | None,
        *,
        stuck: bool = False,
    ) -> VelocityCommand:
        cfg, rec = self.config, self._recovery
        elapsed = now - rec.started
        if rec.phase == "backup":
            nominal = cfg.backup_distance / cfg.backup_speed
            travelled = None
            if pose is not None and rec.start_pose is not None:
                travelled = math.hypot(*(pose[:2] - rec.start_pose[:2]))
            blocked = points is not None and self._zone_counts(points, -1)[0] >= cfg.min_points
            done = (travelled >= cfg.backup_distance) if travelled is not None else elapsed >= nominal
            if blocked or done or elapsed >= 2 * nominal:
                rec.notes.append("backup blocked behind" if blocked else "backed up")
                self._recovery = rec = _Recovery(
                    "rotate",
                    now,
                    pose,
                    turn=rec.turn,
                    notes=rec.notes,
                    last_yaw=None if pose is None else float(pose[2]),
                )
                elapsed = 0.0
            else:
                out = VelocityCommand(-cfg.backup_speed, 0.0, command.stamp)
                reason = f"{rec.notes[0]}; recovery {self.recoveries}: backing up"
                return self._done("backup", reason, command, out, points, stuck=stuck, direction=-1)
        # rotate
        nominal = cfg.rotate_angle / cfg.rotate_speed
        if pose is not None and rec.last_yaw is not None:
            rec.turned += abs(math.remainder(float(pose[2]) - rec.last_yaw, math.tau))
            rec.last_yaw = float(pose[2])
        elif pose is not None:
            rec.last_yaw = float(pose[2])
        done = rec.turned >= cfg.rotate_angle if pose is not None else elapsed >= nominal
        if done or elapsed >= 2 * nominal:
            self._recovery = None
            self._history.clear()
            out = self._collision_filter(command, points)
            steps = ", ".join(rec.notes[1:] + ["rotated"])
            done_note = f"recovery {self.recoveries} done ({steps}): back to the policy"
            self.state = replace(self.state, reason=f"{done_note}; {self.state.reason}")
            return out
        side = "left" if rec.turn > 0 else "right"
        out = VelocityCommand(0.0, rec.turn * cfg.rotate_speed, command.stamp)
        return self._done(
            "rotate", f"{rec.notes[0]}; recovery {self.recoveries}: rotating {side}", command, out, points, stuck=stuck
        )

    def _done(
        self,
        mode: str,
        reason: str,
        cmd_in: VelocityCommand,
        cmd_out: VelocityCommand,
        points: np.ndarray | None,
        *,
        stuck: bool = False,
        direction: int | None = None,
        steer: float | None = None,
    ) -> VelocityCommand:
        if direction is None:
            direction = -1 if cmd_out.linear < 0 else 1
        n_stop = n_slow = 0
        if points is not None:
            n_stop, n_slow = self._zone_counts(points, direction)
        self.state = GuardState(
            mode,
            reason,
            cmd_in,
            cmd_out,
            self._obstacle_distance(points, direction),
            n_stop,
            n_slow,
            self.recoveries,
            stuck,
            steer,
        )
        return cmd_out
