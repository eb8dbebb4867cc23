"""The navigation stack around a policy, as the benchmark and the web demo run it: map and/or guard.

Three modes of driving the same episodes (``pignav-demo eval --mode ... [--guard]``, the web demo's switches):

* **direct**: the policy alone, as in the paper;
* **direct + guard**: the policy, with :class:`pignav_sdk.Guard` between its waypoints and the move;
* **topomap (+ guard)**: :class:`pignav_sdk.TopoNavigator` over the map of the scene's exploration tour
  (:mod:`pignav_demo.explore`), which never sees an episode's goal, and the guard (on unless ``--no-guard``).

The benchmark moves the robot by *step length* (at most 0.25 m along the predicted waypoints per policy
step), not by velocity. :class:`GuardedMotion` is the one place that adapts the guard to that rule, as
``docs/navigation.md`` describes: each step's intended move becomes a `VelocityCommand` over a nominal
``dt``; outside recoveries the robot moves *straight* toward the step's end (the direction the guard checked;
the polyline through the waypoints may curl and start elsewhere), scaled by ``guard.state.linear_scale`` (a
stop turns in place, a steer takes the step along the clear heading);
during a recovery (back up, rotate) the guard's command is applied for one ``dt``.

The guard senses with a simulated planar lidar (360 beams, two heights, so that table legs and low furniture
both count), expressed in the frame of the step's direction of travel: the benchmark's moves may go
sideways along the waypoints, and the guard's zones lie ahead of (or behind) the direction of travel.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from collections import Counter
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from pignav_sdk import Guard, GuardConfig, NavigatorConfig, RangeScan, TopoNavigator, VelocityCommand

from .benchmark import STEP_M, BenchmarkError, Move, OraclePolicy, step_targets
from .expert import Expert, Planner, world_to_robot
from .robot import World
from .scene import ROBOT_RADIUS

MODES = ("direct", "topomap")
DT = 0.5  # s: one benchmark step of 0.25 m at 0.5 m/s
SCAN_HEIGHTS = (0.15, 0.6)  # m above the floor: below furniture tops and table legs' crossbars, and above
SCAN_BEAMS = 360
SCAN_RANGE = 4.0  # m
STEER_ANGLE = math.radians(45)  # the guard's steering range at a stop (the only value tried)


def sim_guard_config() -> GuardConfig:
    """The guard for the simulated Husky (a circle of radius ROBOT_RADIUS) at the benchmark's step rule.

    The stop zone reaches 0.3 m beyond the footprint, more than one 0.25 m step, so that a step that starts
    outside it cannot reach a wall; the zones are 0.1 m wider than the footprint on each side (the simulator's
    5 cm occupancy grid makes its clearance up to ~4 cm smaller than the geometric one, so a door jamb just
    outside a narrower zone still blocked moves); progress is judged over 10 steps (5 s at 0.5 s per step),
    and a recovery backs up 0.3 m in about 3 steps and rotates 90 degrees in about 3 steps. A stop the policy
    does not turn out of turns 0.4 rad (0.8 rad/s for one step) toward the more open side: a robot pressed
    against a wall beside it does not see that wall in its 90 degree camera and would repeat the same blocked
    command until the recovery (see docs/navigation.md for what this changed). Before stopping at all, the guard
    looks for a clear heading within 45 degrees of the command's (steps of 15) and, if there is one, takes a full
    step along it (mode ``steer``): a robot a little off the middle of a doorway goes through instead of stopping
    at the jamb. (Session 5 took half steps: full ones exposed blocked moves until :class:`GuardedMotion` moved
    straight to the step's end; docs/navigation.md.)
    """
    r = ROBOT_RADIUS
    return GuardConfig(front=r, rear=r, half_width=r, side_margin=0.1, stop_margin=0.3, slowdown_margin=0.45,
                       slowdown_ratio=0.5, min_points=3, stop_turn_speed=0.8, steer_angle=STEER_ANGLE,
                       steer_ratio=1.0, stuck_time=5.0, min_progress=0.2,
                       backup_distance=0.3, backup_speed=0.25, rotate_speed=1.0, max_recoveries=3)


def sim_scan(world: World) -> tuple[np.ndarray, np.ndarray, float]:
    """(angles rad, ranges m, range_max m) of the simulated lidar at the robot's pose, robot frame: both heights,
    and a third ring cast in the occupancy grid. The motion rule collides with the grid, whose footprint of a
    prop (a square around it) reaches further than its mesh: without that ring the guard let the robot drive
    into the invisible corners of such squares (scene 0, 3 episodes of 50 hard ones with the map)."""
    angles, ranges = [], []
    for h in SCAN_HEIGHTS:
        a, r = world.range_scan(n_beams=SCAN_BEAMS, max_range_m=SCAN_RANGE, height_m=h)
        angles.append(a)
        ranges.append(r)
    a, r = world.grid_scan(n_beams=SCAN_BEAMS, max_range_m=SCAN_RANGE)
    return np.concatenate(angles + [a]), np.concatenate(ranges + [r]), SCAN_RANGE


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
        self.modes: Counter = Counter()  # steps per guard mode this episode

    def begin_episode(self, world: World, episode: Any) -> None:
        self.guard.reset()
        self.last = None
        self.modes = Counter()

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
        if state.mode == "steer":  # a short step along the clear heading, facing it
            d, turned = step_m * scale, heading + state.steer
            move = Move(0.0, (d * math.cos(turned), d * math.sin(turned), turned))
        elif scale is not None and state.mode in ("drive", "slow") and scale > 0:
            # Straight toward the step's end, the direction the guard checked (the polyline through the
            # waypoints may curl, and its first segment point elsewhere: into a jamb the zone never saw).
            move = Move(0.0, (scale * float(end[0]), scale * float(end[1]), scale * float(end[2])))
        else:  # a stop (turn in place), a recovery command for one dt, or nothing after giving up
            d = out.linear * self.dt
            move = Move(0.0, (d * math.cos(heading), d * math.sin(heading), out.angular * self.dt))
        self.last = GuardStep(state.mode, state.reason, scale, heading, move)
        self.modes[state.mode] += 1
        return move


# ---------------------------------------------------------------------------------------------------------
# The oracle through the map: a privileged stand-in for a checkpoint, to test the map machinery alone


def _image_key(image: Any) -> bytes:
    arr = np.ascontiguousarray(np.asarray(image))
    return hashlib.blake2b(f"{arr.shape}{arr.dtype}".encode() + arr.tobytes(), digest_size=16).digest()


class MapOracle:
    """The A* expert behind the `Policy.step_batch` interface, so that `TopoMap.build` and `TopoNavigator` run
    with perfect perception (``--model oracle --mode topomap``): it separates the map machinery's failures
    from the model's.

    It is privileged: it knows the pose each image was taken at (tour frames and map nodes are registered,
    the goal image at ``begin_episode``; any other image is the current camera frame, at the robot's pose).
    ``distance`` is the path length (straight when the line is free, else the planner's distance field),
    ``relative_pose`` the exact relative pose, ``waypoints`` the expert's, computed for the outputs used.
    """

    provenance = {"sha256": "oracle"}  # the map cache key

    def __init__(self, spacing: float = STEP_M, n_waypoints: int = 10) -> None:
        self.spacing, self.n_waypoints = spacing, n_waypoints
        self._poses: dict[bytes, np.ndarray] = {}
        self.world: World | None = None
        self.planner: Planner | None = None
        self.expert: Expert | None = None

    def attach(self, world: World, planner: Planner | None = None) -> None:
        self.world = world
        self.planner = planner or self.planner or Planner(world.grid)
        self.expert = Expert(self.planner, spacing=self.spacing, n_waypoints=self.n_waypoints)

    def register(self, images, poses) -> None:
        """Remember where each image was taken (world-frame ``(x, y, yaw)``)."""
        for img, pose in zip(images, np.asarray(poses, np.float64), strict=True):
            self._poses[_image_key(img)] = pose.copy()

    def begin_episode(self, world: World, episode, planner: Planner | None = None) -> None:
        self.attach(world, planner)
        self.register([world.render_goal(episode.goal)], [episode.goal])

    def reset(self) -> None:
        pass

    def _pose(self, image) -> np.ndarray:
        pose = self._poses.get(_image_key(image))
        return self.world.pose if pose is None else pose

    def _distance(self, a: np.ndarray, b: np.ndarray, from_a: bool) -> float:
        if self.planner._los(a[:2], b[:2], self.planner.robot_free):
            return float(math.hypot(*(b[:2] - a[:2])))
        src, dst = (a, b) if from_a else (b, a)  # the side shared by the batch: one distance field
        try:
            return float(self.planner.distance_field(src[:2])[self.planner.snap(*dst[:2])])
        except ValueError:
            return math.inf

    def step(self, obs, goal):
        return self.step_batch(obs, [goal])[0]

    def step_batch(self, obs, goals):
        if self.world is None:
            raise BenchmarkError("the map oracle needs attach(world) or begin_episode(world, episode) first")
        obs_list = list(obs) if isinstance(obs, list | tuple) else [obs]
        goal_list = list(goals) if isinstance(goals, list | tuple) else [goals]
        from_obs = len(obs_list) == 1
        if len(obs_list) == 1:
            obs_list = obs_list * len(goal_list)
        if len(goal_list) == 1:
            goal_list = goal_list * len(obs_list)
        a = [self._pose(o) for o in obs_list]
        b = [self._pose(g) for g in goal_list]
        dist = np.array([self._distance(p, q, from_obs) for p, q in zip(a, b, strict=True)])
        dist = np.where(np.isfinite(dist), dist, 100.0)
        rel = np.stack([world_to_robot(p, q[None])[0] for p, q in zip(a, b, strict=True)])
        return _OracleBatch(self, a, b, dist, rel)


class _OracleBatch:
    """`step_batch`'s result: distances and relative poses now, waypoints only for the items indexed."""

    def __init__(self, oracle: MapOracle, a, b, dist, rel) -> None:
        self.oracle, self.a, self.b = oracle, a, b
        self.distance, self.relative_pose = dist, rel

    def __len__(self) -> int:
        return len(self.distance)

    def __getitem__(self, i: int) -> SimpleNamespace:
        try:
            wps = self.oracle.expert.waypoints(self.a[i], self.b[i][:2])
        except ValueError:  # an image taken off the plannable space: stand still
            wps = np.zeros((self.oracle.n_waypoints, 3), np.float32)
        return SimpleNamespace(waypoints=wps, relative_pose=self.relative_pose[i].astype(np.float32),
                               distance=float(self.distance[i]), global_path=wps,
                               metric_waypoint_spacing=self.oracle.spacing, stamp=time.monotonic())


class NavigatorPolicy:
    """A `TopoNavigator` where the benchmark runner expects a policy: ``reset``, ``step`` and
    ``begin_episode`` (passed to the navigator's policy, for the map oracle)."""

    def __init__(self, navigator: TopoNavigator) -> None:
        self.navigator = navigator
        self.replans = 0
        self.relocalisations = 0

    def reset(self) -> None:
        self.navigator.reset()
        self.replans = self.relocalisations = 0

    def begin_episode(self, world: World, episode, planner: Planner | None = None) -> None:
        inner = self.navigator.policy
        if callable(getattr(inner, "begin_episode", None)):
            inner.begin_episode(world, episode, planner)

    def step(self, obs, goal):
        out = self.navigator.step(obs, goal)
        state = out.state
        self.replans += int(state.replanned and state.step > 1)
        self.relocalisations += int(state.localisation == "global" and state.step > 1)
        return out

    @property
    def state(self):
        return self.navigator.state


def episode_stats(policy: Any, motion: GuardedMotion | None) -> dict:
    """Per-episode record of the stack for the benchmark's JSON: the navigator's replans and global
    relocalisations after the first step, its last plan state, and the guard's steps per mode."""
    out: dict = {}
    if isinstance(policy, NavigatorPolicy) and policy.state is not None:
        s = policy.state
        out["navigator"] = {"replans": policy.replans, "relocalisations": policy.relocalisations,
                            "goal_node": s.goal_node, "last_node": s.current_node, "nodes_left": s.nodes_left,
                            "reached": bool(s.reached)}
    if motion is not None:
        out["guard"] = dict(sorted(motion.modes.items()))
    return out


def policy_fingerprint(policy: Any) -> str:
    """sha256 of the checkpoint's weights (from the policy's provenance), or of its parameters for a policy
    made in memory (a random init): the key under which its maps are cached. A policy whose distances go through a
    calibration (`Policy.distance_calibration`) builds other maps from the same weights: its key hashes the
    calibration's knots in too."""
    sha = getattr(policy, "provenance", {}).get("sha256") if isinstance(getattr(policy, "provenance", None),
                                                                       dict) else None
    if not (isinstance(sha, str) and sha):
        model = getattr(policy, "model", None)
        if model is None or not hasattr(model, "state_dict"):
            raise BenchmarkError(f"cannot fingerprint a {type(policy).__name__}: topomap mode needs a PIG-Nav Policy")
        h = hashlib.sha256()
        for name, t in sorted(model.state_dict().items()):
            h.update(name.encode())
            h.update(t.detach().cpu().contiguous().float().numpy().tobytes())
        sha = h.hexdigest()
    cal = getattr(policy, "distance_calibration", None)
    if cal is None:
        return sha
    knots = json.dumps({"predicted": list(cal.predicted), "true": list(cal.true)})
    return hashlib.sha256(f"{sha}:{knots}".encode()).hexdigest()


#: The checkpoint the map's and navigator's thresholds were tuned with (docs/navigation.md).
THRESHOLD_MODEL = "pignav-sim-apt0"
_NOTED: set[str] = set()


def distance_scale(policy: Any) -> tuple[str, str | None]:
    """Which metres ``policy``'s distances are in, and a note when the map's thresholds may not fit them.

    Returns ``(scale, note)``: scale ``"tuned"`` (the checkpoint the thresholds were tuned with), ``"onto NAME"``
    (calibrated onto a checkpoint's scale, `pignav calibrate --reference`), ``"calibrated"`` (onto true metres) or
    ``"raw"`` (another checkpoint's own head); the note (None for the first two) says how to put it on the tuned
    scale. The oracle's distances are exact: ``("exact", None)``."""
    if isinstance(policy, MapOracle):
        return "exact", None
    cal = getattr(policy, "distance_calibration", None)
    onto = (cal.fit or {}).get("onto_reference") if cal is not None else None
    if onto:
        return f"onto {onto}", None
    from pignav_sdk.checkpoint import read_config, resolve

    prov = getattr(policy, "provenance", None)
    sha = prov.get("sha256") if isinstance(prov, dict) else None
    if cal is None and sha and sha == read_config(resolve(THRESHOLD_MODEL))["weights"]["sha256"]:
        return "tuned", None
    fix = (f"`pignav calibrate CKPT --data DIR --direction both --reference {THRESHOLD_MODEL} --out NEW` puts it on "
           "that scale (docs/training.md, \"Onto a reference checkpoint's scale\")")  # fmt: skip
    if cal is not None:
        return "calibrated", (f"this checkpoint's distances are calibrated to true metres, but the map's thresholds "
                              f"are in {THRESHOLD_MODEL}'s metres (its raw 0.75 m closure bar is a true 1.21 m); "
                              f"{fix}")  # fmt: skip
    return "raw", (f"the map's thresholds were tuned with {THRESHOLD_MODEL}'s distance head, and this checkpoint's "
                   f"head may read longer or shorter; {fix}")  # fmt: skip


def map_policy(policy: Any, world: World, planner: Planner | None = None, name: str = "") -> Any:
    """The policy that builds and navigates maps in place of ``policy``: a checkpoint itself, the oracle as
    :class:`MapOracle`; raises `BenchmarkError` for anything without batched steps (the random policy)."""
    if isinstance(policy, OraclePolicy):
        oracle = MapOracle(policy.spacing, policy.n_waypoints)
        oracle.attach(world, planner)
        return oracle
    if not callable(getattr(policy, "step_batch", None)):
        what = f"--model {name}" if name else type(policy).__name__
        raise BenchmarkError(f"maps need a PIG-Nav checkpoint (step_batch + distance head) or the oracle; {what} "
                             "has neither (it drives in --mode direct only)")
    return policy


def navigator_config() -> NavigatorConfig:
    """The navigator's settings in the simulator: the SDK defaults (symmetric scores, goal consensus), a direct
    approach toward the goal image once it is predicted within 2.5 m and the map puts the goal node within 4 m (a
    goal localised to the wrong node is still reached from nearby; a far goal the model calls near is not driven
    at), and plans that avoid driving toward images facing away (``reverse_penalty`` 2: the tour drove the corridor
    and every room's doorway both ways, and a subgoal seen from behind turned the robot round)."""
    return NavigatorConfig(direct_distance=2.5, direct_map_distance=4.0, reverse_penalty=2.0)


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
        info["guard_sensor"] = (f"planar lidar, {SCAN_BEAMS} beams at heights {list(SCAN_HEIGHTS)} m and in the "
                                f"occupancy grid, {SCAN_RANGE} m")
    wrapped = policy
    if mode == "topomap":
        from .explore import load_or_build_map

        if isinstance(policy, OraclePolicy):
            info["oracle"] = "privileged map oracle: exact distances and poses, A* waypoints"
        policy = map_policy(policy, world, planner, model_name)
        info["distance_scale"], note = distance_scale(policy)
        if note and note not in _NOTED:  # once a run, not once a scene
            _NOTED.add(note)
            print(f"note: {note}", file=sys.stderr)
        topomap, path, built = load_or_build_map(world, policy, map_dir=map_dir, planner=planner, progress=progress)
        wrapped = NavigatorPolicy(TopoNavigator(policy, topomap, navigator_config()))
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
    scale = info.get("distance_scale")
    if scale not in (None, "tuned", "exact"):
        line += f"; distances: {scale}"
    return f"mode: {info['mode']} ({line})"


__all__ = ["GuardedMotion", "GuardStep", "MODES", "MapOracle", "NavigatorPolicy", "STEP_M", "build_navstack",
           "describe", "distance_scale", "map_policy", "policy_fingerprint", "sim_guard_config", "sim_scan"]
