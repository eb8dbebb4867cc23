"""From predicted waypoints to wheel commands: a tracking controller and a stale-command watchdog.

This is the part a robot stack embeds between `Policy.step` and its base driver::

    controller = WaypointController(max_linear=0.5, max_angular=1.0)
    watchdog = CommandWatchdog(timeout=0.5)
    out = policy.step(obs, goal)
    watchdog.update(controller.command(out))
    ...  # in the base driver's loop, at its own rate:
    v, w = watchdog.current()          # zero once the newest command is older than 0.5 s
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError, InvalidInputError


@dataclass(frozen=True)
class VelocityCommand:
    """A body-frame velocity: `linear` m/s along x (forward), `angular` rad/s about z (counter-clockwise)."""

    linear: float
    angular: float
    stamp: float  # time.monotonic() of the prediction it came from

    def __iter__(self):
        return iter((self.linear, self.angular))


ZERO = (0.0, 0.0)


@dataclass
class WaypointController:
    """Tracks one predicted waypoint with pure pursuit (default) or a PD heading law.

    Args:
        waypoint_index: which of the N predicted waypoints to steer at (0 = nearest); further ones give
            smoother but wider turns.
        max_linear: speed limit, m/s (>= 0); `max_reverse` is the reverse limit (0 = never reverse).
        max_angular: turn-rate limit, rad/s.
        mode: ``"pure_pursuit"`` (curvature 2y / L^2 toward the waypoint) or ``"pd"``
            (w = kp * heading_error + kd * d/dt heading_error).
        rotate_threshold: if the waypoint's bearing exceeds this (rad), turn in place first. A waypoint
            behind the robot (x <= 0) is always turned towards in place unless `max_reverse` > 0.
        stop_distance: command zero when the predicted distance to the goal is below this (m),
            or ``None`` to ignore the distance head.
        lookahead_time: seconds in which the controller aims to cover the distance to the waypoint.
    """

    waypoint_index: int = 1
    max_linear: float = 0.5
    max_angular: float = 1.0
    max_reverse: float = 0.0
    mode: str = "pure_pursuit"
    rotate_threshold: float = math.radians(60)
    stop_distance: float | None = None
    lookahead_time: float = 1.0
    kp: float = 1.5
    kd: float = 0.1

    def __post_init__(self) -> None:
        if self.mode not in ("pure_pursuit", "pd"):
            raise ConfigError(f"mode must be 'pure_pursuit' or 'pd', got {self.mode!r}")
        for name in ("max_linear", "max_angular", "lookahead_time"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.max_reverse >= 0:
            raise ConfigError(f"max_reverse must be >= 0 (0 = never reverse), got {self.max_reverse}")
        if not (isinstance(self.waypoint_index, int) and self.waypoint_index >= 0):
            raise ConfigError(f"waypoint_index must be an integer >= 0, got {self.waypoint_index!r}")
        if not 0 < self.rotate_threshold <= math.pi:
            raise ConfigError(f"rotate_threshold must be in (0, pi] radians, got {self.rotate_threshold}")
        if self.stop_distance is not None and not self.stop_distance >= 0:
            raise ConfigError(f"stop_distance must be None or >= 0 metres, got {self.stop_distance}")
        self._last_error: float | None = None
        self._last_stamp: float | None = None

    def reset(self) -> None:
        """Forget the derivative state (call at the start of an episode)."""
        self._last_error = self._last_stamp = None

    def command(self, out) -> VelocityCommand:
        """A `StepOutput` (single step) -> `VelocityCommand` within the limits."""
        waypoints = np.asarray(out.waypoints)
        if waypoints.ndim != 2:
            raise InvalidInputError(
                "WaypointController.command takes a single-step StepOutput (waypoints N x 3), "
                f"got waypoints of shape {waypoints.shape}; index a batched output first: out[i]"
            )
        distance = out.distance
        if self.stop_distance is not None and distance is not None and float(distance) < self.stop_distance:
            return VelocityCommand(0.0, 0.0, out.stamp)
        i = min(self.waypoint_index, len(waypoints) - 1)
        x, y = float(waypoints[i, 0]), float(waypoints[i, 1])
        bearing = math.atan2(y, x)
        L2 = x * x + y * y
        if L2 < 1e-8:
            return VelocityCommand(0.0, 0.0, out.stamp)
        reversing = self.max_reverse > 0 and x < 0
        if not reversing and (abs(bearing) > self.rotate_threshold or x <= 0):
            w = math.copysign(self.max_angular, bearing)
            return VelocityCommand(0.0, w, out.stamp)
        v = math.copysign(math.sqrt(L2), x) / self.lookahead_time
        v = float(np.clip(v, -self.max_reverse, self.max_linear))
        if self.mode == "pure_pursuit":
            w = v * 2.0 * y / L2
        else:
            err = bearing if x >= 0 else math.atan2(-y, -x)
            dt = out.stamp - self._last_stamp if self._last_stamp is not None else 0.0
            d = (err - self._last_error) / dt if self._last_error is not None and dt > 1e-6 else 0.0
            self._last_error, self._last_stamp = err, out.stamp
            w = self.kp * err + self.kd * d
        if abs(w) > self.max_angular:  # keep the curvature: slow down rather than cut the turn
            scale = self.max_angular / abs(w)
            w *= scale
            if self.mode == "pure_pursuit":
                v *= scale
        return VelocityCommand(v, w, out.stamp)


class CommandWatchdog:
    """Holds the newest command and returns zero velocity once it is older than `timeout` seconds.

    Thread-safe: the policy thread calls `update`, the base driver's loop calls `current`.
    """

    def __init__(self, timeout: float = 0.5, clock=time.monotonic) -> None:
        if timeout <= 0:
            raise ConfigError(f"timeout must be > 0 seconds, got {timeout}")
        self.timeout = timeout
        self._clock = clock
        self._lock = threading.Lock()
        self._command: VelocityCommand | None = None

    def update(self, command: VelocityCommand) -> None:
        with self._lock:
            if self._command is None or command.stamp >= self._command.stamp:
                self._command = command

    def is_stale(self, now: float | None = None) -> bool:
        now = self._clock() if now is None else now
        with self._lock:
            return self._command is None or now - self._command.stamp > self.timeout

    def current(self, now: float | None = None) -> tuple[float, float]:
        """(linear m/s, angular rad/s) to send now: the newest command, or (0, 0) if stale or none."""
        now = self._clock() if now is None else now
        with self._lock:
            command = self._command
        if command is None or now - command.stamp > self.timeout:
            return ZERO
        return (command.linear, command.angular)
