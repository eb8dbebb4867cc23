"""The navigation stack around a policy, as the benchmark and the web demo run it: map and/or guard.

Three modes of driving the same episodes (``pignav-demo eval --mode ... [--guard]``, the web demo's switches):

* **direct**: the policy alone, as in the paper;
* **direct + guard**: the policy, with :class:`pignav_sdk.Guard` between its waypoints and the move;
* **topomap (+ guard)**: :class:`pignav_sdk.TopoNavigator` over the map of the scene's exploration tour
  (:mod:`pignav_demo.explore`), which never sees an episode's goal, and the guard (on unless ``--no-guard``).

The benchmark moves the robot by *step length* (at most 0.25 m along the predicted waypoints per policy
step), not by velocity. :class:`GuardedMotion` is the one place that adapts the guard to that rule, as
``docs/navigation.md`` describes: each step's intended move becomes a `VelocityCommand` over a nominal
``dt``; outside recoveries the step length is scaled by ``guard.state.linear_scale`` (a stop turns in place);
during a recovery (back up, rotate) the guard's command is applied for one ``dt``.

The guard senses with a simulated planar lidar (360 beams, two heights, so that table legs and low furniture
both count), expressed in the frame of the step's direction of travel: the benchmark's moves may go
sideways along the waypoints, and the guard's zones lie ahead of (or behind) the direction of travel.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pignav_sdk import Guard, GuardConfig, NavigatorConfig, RangeScan, TopoNavigator, VelocityCommand

from .benchmark import STEP_M, BenchmarkError, Move, step_targets
from .robot import World
from .scene import ROBOT_RADIUS

MODES = ("direct", "topomap")
DT = 0.5  # s: one benchmark step of 0.25 m at 0.5 m/s
SCAN_HEIGHTS = (0.15, 0.6)  # m above the floor: below furniture tops and table legs' crossbars, and above
SCAN_BEAMS = 360
SCAN_RANGE = 4.0  # m


def sim_guard_config() -> GuardConfig:
    """The guard for the simulated Husky (a circle of radius ROBOT_RADIUS) at the benchmark's step rule.

    The stop zone reaches 0.3 m beyond the footprint, more than one 0.25 m step, so that a step that starts
    outside it cannot reach a wall; progress is judged over 10 steps (5 s at 0.5 s per step), and a recovery
    backs up 0.3 m in about 3 steps and rotates 90 degrees in about 3 steps.
    """
    r = ROBOT_RADIUS
    return GuardConfig(front=r, rear=r, half_width=r, side_margin=0.05, stop_margin=0.3, slowdown_margin=0.45,
                       slowdown_ratio=0.5, min_points=3, stuck_time=5.0, min_progress=0.2, backup_distance=0.3,
                       backup_speed=0.25, rotate_speed=1.0, max_recoveries=3)


def sim_scan(world: World) -> tuple[np.ndarray, np.ndarray, float]:
    """(angles rad, ranges m, range_max m) of the simulated lidar at the robot's pose, robot frame, both heights."""
    angles, ranges = [], []
    for h in SCAN_HEIGHTS:
        a, r = world.range_scan(n_beams=SCAN_BEAMS, max_range_m=SCAN_RANGE, height_m=h)
        angles.append(a)
        ranges.append(r)
    return np.concatenate(angles), np.concatenate(ranges), SCAN_RANGE


@dataclass(frozen=True)
class GuardStep:
    """What :class:`GuardedMotion` did at one step (for the web demo's readout and for tests)."""

    mode: str  # the guard's mode: drive / slow / stop / backup / rotate / failed
    reason: str
    linear_scale: float | None
    heading: float  # rad, robot frame: direction of the intended step
    move: Move


class GuardedMotion:
    """The benchmark runner's motion hook that puts a :class:`pignav_sdk.Guard` between policy and move.

    Use: ``EpisodeRunner(world, policy, motion=GuardedMotion())``. See the module docstring.

    Args:
        config: the guard's configuration (default :func:`sim_guard_config`).
        dt: nominal seconds per step; the guard's clock is ``step * dt``.
    """

    def __init__(self, config: GuardConfig | None = None, *, dt: float = DT) -> None:
        self.guard = Guard(config if config is not None else sim_guard_config())
        self.dt = float(dt)
        self.last: GuardStep | None = None

    def begin_episode(self, world: World, episode: Any) -> None:
        self.guard.reset()
        self.last = None

    def move(self, world: World, wps: np.ndarray, step_m: float, step: int) -> Move:
        targets = step_targets(wps, step_m)
        end = targets[-1]
        pts = np.concatenate([np.zeros((1, 2)), targets[:, :2]], 0)
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        heading = math.atan2(end[1], end[0]) if math.hypot(end[0], end[1]) > 1e-6 else 0.0
        now = step * self.dt
        cmd = VelocityCommand(length / self.dt, float(end[2]) / self.dt, now)
        angles, ranges, range_max = sim_scan(world)
        # Points in the frame of the direction of travel: the guard's zones lie ahead of / behind it.
        scan = RangeScan(angles=angles - heading, ranges=ranges, range_max=range_max)
        out = self.guard.filter(cmd, scan=scan, pose=world.pose, now=now)
        state = self.guard.state
        scale = state.linear_scale
        if scale is not None and state.mode in ("drive", "slow") and scale > 0:
            move = Move(step_m * scale)
        else:  # a stop (turn in place), a recovery command for one dt, or nothing after giving up
            d = out.linear * self.dt
            move = Move(0.0, (d * math.cos(heading), d * math.sin(heading), out.angular * self.dt))
        self.last = GuardStep(state.mode, state.reason, scale, heading, move)
        return move


def policy_fingerprint(policy: Any) -> str:
    """sha256 of the checkpoint's weights (from the policy's provenance), or of its parameters for a policy
    made in memory (a random init): the key under which its maps are cached."""
    sha = getattr(policy, "provenance", {}).get("sha256") if isinstance(getattr(policy, "provenance", None),
                                                                       dict) else None
    if isinstance(sha, str) and sha:
        return sha
    model = getattr(policy, "model", None)
    if model is None or not hasattr(model, "state_dict"):
        raise BenchmarkError(f"cannot fingerprint a {type(policy).__name__}: topomap mode needs a PIG-Nav Policy")
    h = hashlib.sha256()
    for name, t in sorted(model.state_dict().items()):
        h.update(name.encode())
        h.update(t.detach().cpu().contiguous().float().numpy().tobytes())
    return h.hexdigest()


def check_topomap_policy(policy: Any, name: str = "") -> None:
    """Raise `BenchmarkError` unless ``policy`` can drive a `TopoNavigator` (a checkpoint with batched steps)."""
    if not callable(getattr(policy, "step_batch", None)):
        what = f"--model {name}" if name else type(policy).__name__
        raise BenchmarkError(f"topomap mode needs a PIG-Nav checkpoint (step_batch + distance head); {what} has "
                             "none: use --mode direct for the oracle / random reference policies")


def navigator_config() -> NavigatorConfig:
    """The navigator's settings in the simulator (the SDK defaults)."""
    return NavigatorConfig()


def build_navstack(policy: Any, world: World, *, mode: str = "direct", guard: bool | None = None,
                   map_dir: str | None = None, model_name: str = "", planner=None,
                   progress: bool = False) -> tuple[Any, GuardedMotion | None, dict]:
    """Wrap ``policy`` for ``mode`` and make the motion hook: ``(policy_like, motion or None, info)``.

    ``guard=None`` means the mode's default (off for direct, on for topomap). In topomap mode the map is the
    scene's exploration tour, loaded from ``map_dir``'s cache or built (and saved) with ``policy``.
    ``info`` records the mode, the guard and the map (for the benchmark's JSON).
    """
    if mode not in MODES:
        raise BenchmarkError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    use_guard = (mode == "topomap") if guard is None else bool(guard)
    info: dict = {"mode": mode, "guard": use_guard}
    if use_guard:
        info["guard_config"] = {k: v for k, v in vars(sim_guard_config()).items() if not k.endswith("polygon")}
        info["guard_sensor"] = f"planar lidar, {SCAN_BEAMS} beams at heights {list(SCAN_HEIGHTS)} m, {SCAN_RANGE} m"
    wrapped = policy
    if mode == "topomap":
        from .explore import load_or_build_map

        check_topomap_policy(policy, model_name)
        topomap, path, built = load_or_build_map(world, policy, map_dir=map_dir, planner=planner, progress=progress)
        wrapped = TopoNavigator(policy, topomap, navigator_config())
        kinds = [e.kind for e in topomap.edges]
        info["map"] = {"path": str(path) if path is not None else None, "built": built, "nodes": len(topomap),
                       "consecutive": kinds.count("consecutive"), "closures": kinds.count("closure"),
                       "components": len(topomap.components())}
    return wrapped, (GuardedMotion() if use_guard else None), info


def describe(info: dict) -> str:
    """One line for the printed table: which stack ran."""
    line = {"direct": "policy alone", "topomap": "topological map"}[info["mode"]]
    line += " + guard" if info["guard"] else " (no guard)" if info["mode"] == "topomap" else ""
    m = info.get("map")
    if m:
        line += (f"; map: {m['nodes']} nodes, {m['consecutive']} consecutive + {m['closures']} closure edges, "
                 f"{m['components']} component(s){' (built now)' if m['built'] else ' (cached)'}")
    return f"mode: {info['mode']} ({line})"


__all__ = ["GuardedMotion", "GuardStep", "MODES", "STEP_M", "build_navstack", "describe", "policy_fingerprint",
           "sim_guard_config", "sim_scan", "check_topomap_policy"]
