"""The web demo's simulation: one thread owns PyBullet, one worker thread runs the policy.

Threads and who owns what:

- the **simulation thread** (:class:`Simulation`) owns the :class:`~pignav_demo.robot.World` (PyBullet holds
  the GIL while it renders). It drains a command queue (goals from clicks, reset, pause, speed, model),
  renders observations and goal images, applies each policy step to the world (collision-checked) and, about
  30 times a second, hands a :class:`FrameState` to the view, with the robot's pose interpolated between
  policy steps so that the motion is smooth;
- the **policy worker** (:class:`PolicyWorker`) holds a latest-observation slot: the simulation thread puts
  ``(observation, goal image)`` there, the worker runs the driver (a :class:`~pignav_sdk.Policy`, or the
  A* expert / a random policy) and posts the :class:`~pignav_sdk.StepOutput` back. A step that raises stops
  the robot and reports the error; both threads keep running;
- viser's callbacks (in viser's threads) only call :meth:`Simulation.submit`.

World frame: x east, y north, z up, metres; poses ``(x, y, yaw)``, yaw counter-clockwise radians.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from pignav_sdk import Policy, StepOutput, list_pretrained

from .expert import Expert, Planner, path_length, resample, robot_to_world, world_to_robot
from .robot import World, wrap_angle
from .serve_goal import GoalPick, goal_from_click

log = logging.getLogger("pignav_demo.serve")

DEFAULT_MODEL = "pignav-sim-apt0"
REFERENCE_MODELS = ("oracle", "random")
MAX_STEPS = 100  # the benchmark's episode limit
SUCCESS_RADIUS = 0.5  # metres, the benchmark's success rule
SPACING = 0.25  # metres, at most this far per policy step
STUCK_WINDOW = 15  # steps
STUCK_DISTANCE = 0.3  # metres: less net displacement than this over STUCK_WINDOW steps is "stuck"
TICK_HZ = 30.0


class ModelSpecError(ValueError):
    """``--model`` names neither a bundled checkpoint, a checkpoint directory, nor a reference policy."""


# ---------------------------------------------------------------------------------------------------------
# Drivers: what turns (observation, goal) into a StepOutput


class Driver(Protocol):
    """Something that drives the robot. Images are RGB uint8; poses are world frame (privileged drivers only)."""

    name: str

    def step(self, obs: np.ndarray, goal_image: np.ndarray, *, pose: np.ndarray, goal_pose: np.ndarray
             ) -> StepOutput: ...


class PolicyDriver:
    """A PIG-Nav :class:`~pignav_sdk.Policy`: sees only the two images."""

    def __init__(self, policy: Policy, name: str) -> None:
        self.policy, self.name = policy, name

    def step(self, obs, goal_image, *, pose, goal_pose) -> StepOutput:
        return self.policy.step(obs, goal_image)


class OracleDriver:
    """The A* expert (privileged: it knows the poses), reported in the policy's output format."""

    name = "oracle"

    def __init__(self, planner: Planner, spacing: float = SPACING) -> None:
        self.planner = planner
        self.expert = Expert(planner, spacing=spacing)
        self.spacing = spacing

    def step(self, obs, goal_image, *, pose, goal_pose) -> StepOutput:
        path = self.planner.shortest_path(pose[:2], goal_pose[:2])
        total = path_length(path)
        pts = resample(path, np.linspace(0.0, total, 11)[1:])
        yaws = np.append(np.arctan2(np.diff(pts[:, 1]), np.diff(pts[:, 0])), goal_pose[2])
        global_path = world_to_robot(pose, np.concatenate([pts, yaws[:, None]], 1)).astype(np.float32)
        return StepOutput(
            waypoints=self.expert.waypoints(pose, goal_pose[:2]),
            relative_pose=world_to_robot(pose, np.asarray(goal_pose, float)[None])[0].astype(np.float32),
            distance=float(total),
            global_path=global_path,
            metric_waypoint_spacing=self.spacing,
            stamp=time.monotonic(),
        )


class RandomDriver:
    """Random waypoints (a lower bound): a random forward-biased arc, seeded."""

    name = "random"

    def __init__(self, seed: int = 0, spacing: float = SPACING) -> None:
        self.rng = np.random.default_rng(seed)
        self.spacing = spacing

    def step(self, obs, goal_image, *, pose, goal_pose) -> StepOutput:
        turn = self.rng.uniform(-0.6, 0.6)
        yaw = np.cumsum(np.full(10, turn / 3))
        xy = np.cumsum(self.spacing * np.stack([np.cos(yaw), np.sin(yaw)], 1), 0)
        wps = np.concatenate([xy, yaw[:, None]], 1).astype(np.float32)
        return StepOutput(wps, None, None, None, self.spacing, time.monotonic())


@dataclass(frozen=True)
class ModelSpec:
    """What ``--model`` resolved to: ``kind`` is ``"policy"``, ``"oracle"`` or ``"random"``."""

    kind: str
    name: str
    notice: str = ""


def available_models() -> list[str]:
    """The names the model selector offers: the bundled checkpoints, then ``oracle`` and ``random``."""
    return [*list_pretrained(), *REFERENCE_MODELS]


def resolve_model(name: str | None) -> ModelSpec:
    """Resolve ``--model`` (``None``: the default bundled checkpoint, falling back as documented).

    Raises:
        ModelSpecError: for a name that is neither bundled, a directory, ``oracle`` nor ``random``.
    """
    import os

    bundled = list_pretrained()
    if name is None:
        if DEFAULT_MODEL in bundled:
            return ModelSpec("policy", DEFAULT_MODEL)
        if bundled:
            return ModelSpec("policy", bundled[0], f"The default checkpoint {DEFAULT_MODEL!r} is not bundled; "
                                                   f"using {bundled[0]!r}.")
        return ModelSpec("oracle", "oracle", "No trained model is bundled with this install: driving with the "
                                             "A* expert (--model oracle) instead of a PIG-Nav policy.")
    if name in REFERENCE_MODELS:
        return ModelSpec(name, name)
    if name in bundled or os.path.isdir(os.path.expanduser(name)):
        return ModelSpec("policy", name)
    choices = ", ".join([*bundled, *REFERENCE_MODELS])
    raise ModelSpecError(f"--model {name!r} is not a bundled checkpoint, a checkpoint directory, or a reference "
                         f"policy; choose one of: {choices} (or pass a checkpoint directory)")


def make_driver(spec: ModelSpec, planner: Planner, *, seed: int = 0) -> Driver:
    """Build the driver for a resolved spec (loads the checkpoint for ``kind == "policy"``)."""
    if spec.kind == "oracle":
        return OracleDriver(planner)
    if spec.kind == "random":
        return RandomDriver(seed)
    return PolicyDriver(Policy.from_pretrained(spec.name), spec.name)


# ---------------------------------------------------------------------------------------------------------
# One episode: the benchmark's rules


def drive_step(world: World, waypoints: np.ndarray, max_dist: float = SPACING):
    """Move the robot along predicted ``waypoints`` (N, 3) robot frame by at most ``max_dist`` metres.

    The robot follows the polyline (0, 0) -> waypoint 1 -> ... and stops after ``max_dist`` metres of it (or
    at its end), taking the yaw interpolated along the way; the move is collision-checked by the World (a
    blocked move stops at the last free point). Returns the World's ``MoveResult``.
    """
    wps = np.asarray(waypoints, float).reshape(-1, 3)
    pts = np.concatenate([[[0.0, 0.0]], wps[:, :2]], 0)
    yaws = np.unwrap(np.concatenate([[0.0], wps[:, 2]]))
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = min(max_dist, cum[-1])
    if cum[-1] < 1e-6:  # turn in place towards the first waypoint's heading
        return world.move_relative(0.0, 0.0, float(wrap_angle(wps[0, 2])))
    x, y = np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])
    yaw = float(wrap_angle(np.interp(s, cum, yaws)))
    return world.move_relative(float(x), float(y), yaw)


@dataclass
class Episode:
    """Bookkeeping for one navigation episode (world frame; metres)."""

    start: np.ndarray
    goal: np.ndarray
    goal_image: np.ndarray
    geodesic: float
    steps: int = 0
    path_length: float = 0.0
    collisions: int = 0
    status: str = "navigating"  # navigating / reached / gave_up / stuck / error
    trail: list = field(default_factory=list)

    @property
    def spl(self) -> float:
        """SPL = S * d / max(p, d) (the paper's definition)."""
        if self.status != "reached":
            return 0.0
        d = self.geodesic
        return d / max(self.path_length, d) if d > 0 else 1.0

    def record_move(self, pose: np.ndarray, move, *, max_steps: int = MAX_STEPS,
                    success_radius: float = SUCCESS_RADIUS) -> None:
        """Account for one policy step that ended at ``pose`` and update :attr:`status`."""
        self.steps += 1
        self.path_length += float(move.distance)
        self.collisions += int(move.collided)
        self.trail.append((float(pose[0]), float(pose[1])))
        if math.hypot(pose[0] - self.goal[0], pose[1] - self.goal[1]) <= success_radius:
            self.status = "reached"
        elif self.steps >= max_steps:
            self.status = "gave_up"
        elif self.steps >= STUCK_WINDOW:
            a, b = np.asarray(self.trail[-STUCK_WINDOW - 1]), np.asarray(self.trail[-1])
            if np.hypot(*(b - a)) < STUCK_DISTANCE:
                self.status = "stuck"


# ---------------------------------------------------------------------------------------------------------
# The policy worker


@dataclass
class StepRequest:
    episode_id: int
    obs: np.ndarray
    goal_image: np.ndarray
    pose: np.ndarray
    goal_pose: np.ndarray


@dataclass
class StepResult:
    episode_id: int
    pose: np.ndarray  # where the observation was taken
    output: StepOutput | None
    error: str | None
    latency_s: float


class PolicyWorker:
    """Runs the driver in its own thread on the latest request (older unserved requests are dropped)."""

    def __init__(self, driver: Driver) -> None:
        self.driver = driver
        self._cond = threading.Condition()
        self._request: StepRequest | None = None
        self._load: tuple[ModelSpec, Any] | None = None
        self._results: queue.Queue = queue.Queue()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="pignav-policy", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout=10)

    def submit(self, req: StepRequest) -> None:
        with self._cond:
            self._request = req  # the latest-observation slot
            self._cond.notify_all()

    def load(self, spec: ModelSpec, planner: Planner) -> None:
        """Switch drivers in the worker thread (checkpoint loading does not stall the simulation)."""
        with self._cond:
            self._load = (spec, planner)
            self._cond.notify_all()

    def poll(self):
        """The next finished item (a :class:`StepResult`, or ``("loaded"|"load_failed", name, msg)``) or None."""
        try:
            return self._results.get_nowait()
        except queue.Empty:
            return None

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._stop and self._request is None and self._load is None:
                    self._cond.wait()
                if self._stop:
                    return
                load, self._load = self._load, None
                req = None
                if load is None:
                    req, self._request = self._request, None
            if load is not None:
                spec, planner = load
                try:
                    self.driver = make_driver(spec, planner)
                    self._results.put(("loaded", spec.name, ""))
                except Exception as e:  # a broken checkpoint must not take the demo down
                    self._results.put(("load_failed", spec.name, f"{type(e).__name__}: {e}"))
                continue
            t0 = time.perf_counter()
            try:
                out = self.driver.step(req.obs, req.goal_image, pose=req.pose, goal_pose=req.goal_pose)
                _check_output(out)
                res = StepResult(req.episode_id, req.pose, out, None, time.perf_counter() - t0)
            except Exception as e:
                log.error("policy step failed:\n%s", traceback.format_exc())
                res = StepResult(req.episode_id, req.pose, None, f"{type(e).__name__}: {e}", time.perf_counter() - t0)
            self._results.put(res)


def _check_output(out) -> None:
    if not isinstance(out, StepOutput):
        raise TypeError(f"the driver returned {type(out).__name__}, expected a pignav_sdk.StepOutput")
    wps = np.asarray(out.waypoints)
    if wps.ndim != 2 or wps.shape[1] != 3 or not np.all(np.isfinite(wps)):
        raise ValueError(f"the driver returned waypoints of shape {wps.shape} (expected (N, 3), finite)")


# ---------------------------------------------------------------------------------------------------------
# What the view draws


@dataclass
class FrameState:
    """Everything the page shows, as of one tick. ``*_version`` counters change when that part changed."""

    t: float = 0.0
    robot_pose: np.ndarray = field(default_factory=lambda: np.zeros(3))  # displayed (interpolated)
    status: str = "idle"  # idle / navigating / reached / gave_up / stuck / error
    paused: bool = False
    model: str = ""
    notice: str = ""  # banner: no trained model bundled, model switch results
    message: str = ""  # last refused click or error
    text_version: int = 0
    obs_image: np.ndarray | None = None
    obs_version: int = 0
    goal_image: np.ndarray | None = None
    goal_pose: np.ndarray | None = None
    goal_version: int = 0
    pred_waypoints: np.ndarray | None = None  # (N, 3) world frame
    pred_global_path: np.ndarray | None = None  # (M, 3) world frame
    pred_version: int = 0
    trail: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    trail_version: int = 0
    readouts: dict = field(default_factory=dict)
    steps: int = 0
    path_length: float = 0.0
    collisions: int = 0
    spl: float | None = None
    geodesic: float | None = None
    policy_hz: float = 0.0
    pose_hz: float = 0.0
    latency_ms: float = 0.0


class View(Protocol):
    def push(self, frame: FrameState) -> None: ...


def _rate(stamps) -> float:
    """Median rate (Hz) of a sequence of timestamps (seconds)."""
    if len(stamps) < 3:
        return 0.0
    dt = np.diff(np.asarray(stamps))
    dt = dt[dt > 0]
    return float(1.0 / np.median(dt)) if len(dt) else 0.0


class Simulation:
    """The simulation thread; see the module docstring.

    Args:
        world: the PyBullet world (only this object's thread touches it after :meth:`start`).
        driver: the initial driver.
        view: receives a :class:`FrameState` every tick (``None``: nobody watches).
        step_hz: at most this many policy steps per second (the "speed" control).
        start_pose: where "reset robot" puts the robot (default: a free point near the corridor's middle).
        notice: a banner to show (e.g. that no trained model is bundled).
    """

    def __init__(self, world: World, driver: Driver, *, view: View | None = None, step_hz: float = 10.0,
                 start_pose=None, notice: str = "", seed: int = 0, tick_hz: float = TICK_HZ) -> None:
        self.world = world
        self.planner = Planner(world.grid)
        self.worker = PolicyWorker(driver)
        self.view = view
        self.step_hz = float(step_hz)
        self.tick_hz = float(tick_hz)
        self.rng = np.random.default_rng(seed)
        self._commands: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pignav-sim", daemon=True)
        self.start_pose = np.asarray(start_pose if start_pose is not None else self._default_start(), float)
        world.set_pose(self.start_pose)
        self.episode: Episode | None = None
        self._episode_id = 0
        self._awaiting = False
        self._next_step_t = 0.0
        self._seg = (self.start_pose.copy(), self.start_pose.copy(), 0.0, 1.0)  # from, to, t0, duration
        self._step_stamps: deque = deque(maxlen=120)
        self._pose_stamps: deque = deque(maxlen=300)
        self._latencies: deque = deque(maxlen=120)
        self.frame = FrameState(robot_pose=self.start_pose.copy(), model=driver.name, notice=notice)
        self.frame.trail = np.asarray([self.start_pose[:2]])
        self._bump_text()
        self.error_count = 0

    # ------------------------------------------------------------------------------------------ public
    def start(self) -> None:
        self.worker.start()
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=10)
        self.worker.stop()

    def submit(self, kind: str, **args) -> None:
        """Enqueue a command (thread-safe; the only thing viser callbacks do). Kinds: ``click`` (origin,
        direction, client), ``goal`` (pose), ``random_goal``, ``reset``, ``pause`` (paused), ``speed``
        (step_hz), ``model`` (name)."""
        self._commands.put((kind, args))

    def stats(self) -> dict:
        """Median rates measured so far: policy steps/s, pose updates/s (while moving), inference ms."""
        return {"policy_hz": _rate(self._step_stamps), "pose_hz": _rate(self._pose_stamps),
                "latency_ms": 1000 * float(np.median(self._latencies)) if self._latencies else 0.0,
                "policy_samples": len(self._step_stamps), "pose_samples": len(self._pose_stamps)}

    def snapshot(self) -> FrameState:
        """A copy of the current frame state (for tests and scripts)."""
        return replace(self.frame)

    # ------------------------------------------------------------------------------------------ internals
    def _default_start(self) -> np.ndarray:
        desc = self.world.scene.description
        corridor = next((r for r in desc.rooms if r.kind == "corridor"), desc.rooms[0])
        x0, y0, x1, y1 = corridor.rect
        r, c = self.planner.snap((x0 + x1) / 2, (y0 + y1) / 2)
        x, y = self.world.grid.cell_to_world(r, c)
        return np.array([float(x), float(y), 0.0])

    def _bump_text(self) -> None:
        self.frame.text_version += 1

    def _run(self) -> None:
        period = 1.0 / self.tick_hz
        while not self._stop.is_set():
            t0 = time.monotonic()
            try:
                self._tick(t0)
            except Exception as e:  # keep serving whatever happens in one tick
                self.error_count += 1
                log.error("simulation tick failed:\n%s", traceback.format_exc())
                self._fail(f"simulation error: {type(e).__name__}: {e}")
            if self.view is not None:
                try:
                    self.view.push(self.frame)
                except Exception:
                    log.error("view update failed:\n%s", traceback.format_exc())
            self._stop.wait(max(0.0, period - (time.monotonic() - t0)))

    def _tick(self, now: float) -> None:
        while True:
            try:
                kind, args = self._commands.get_nowait()
            except queue.Empty:
                break
            self._handle(kind, args)
        while (item := self.worker.poll()) is not None:
            self._handle_result(item, now)
        ep = self.episode
        if (ep is not None and ep.status == "navigating" and not self.frame.paused and not self._awaiting
                and now >= self._next_step_t):
            pose = self.world.pose
            obs = self.world.render()
            self.frame.obs_image, self.frame.obs_version = obs, self.frame.obs_version + 1
            self.worker.submit(StepRequest(self._episode_id, obs, ep.goal_image, pose, ep.goal.copy()))
            self._awaiting = True
            self._next_step_t = now + 1.0 / max(self.step_hz, 1e-3)
        # interpolated display pose
        p_from, p_to, t_start, dur = self._seg
        a = min(1.0, max(0.0, (now - t_start) / dur))
        delta = np.array([p_to[0] - p_from[0], p_to[1] - p_from[1], float(wrap_angle(p_to[2] - p_from[2]))])
        shown = p_from + a * delta
        if np.any(np.abs(shown - self.frame.robot_pose) > 1e-6):
            self._pose_stamps.append(now)
        self.frame.robot_pose = shown
        self.frame.t = now
        st = self.stats()
        self.frame.policy_hz, self.frame.pose_hz, self.frame.latency_ms = st["policy_hz"], st["pose_hz"], st["latency_ms"]

    def _handle(self, kind: str, args: dict) -> None:
        if kind == "click":
            pick = goal_from_click(args["origin"], args["direction"], self.world.scene.description,
                                   self.planner.is_plannable)
            if isinstance(pick, GoalPick):
                self._start_episode(np.asarray(pick.pose, float))
            else:
                self.frame.message = pick.message
                self._bump_text()
        elif kind == "goal":
            pose = np.asarray(args["pose"], float)
            if not self.planner.is_plannable(pose[0], pose[1]):
                self.frame.message = f"The robot cannot reach ({pose[0]:.2f}, {pose[1]:.2f}) m; pick open floor."
                self._bump_text()
            else:
                self._start_episode(pose)
        elif kind == "random_goal":
            self._start_episode(self._random_goal())
        elif kind == "reset":
            self._cancel_episode()
            self.world.set_pose(self.start_pose)
            self._snap_display(self.start_pose)
            self.frame.trail, self.frame.trail_version = np.asarray([self.start_pose[:2]]), self.frame.trail_version + 1
            self.frame.status, self.frame.message = "idle", "Robot reset; click on the floor to set a goal."
            self._clear_predictions()
            self._bump_text()
        elif kind == "pause":
            self.frame.paused = bool(args["paused"])
            self._bump_text()
        elif kind == "speed":
            self.step_hz = float(args["step_hz"])
        elif kind == "model":
            spec = resolve_model(args["name"])
            self.worker.load(spec, self.planner)
            self.frame.notice = f"Loading model {spec.name!r}..."
            self._bump_text()
        else:
            raise ValueError(f"unknown command {kind!r}")

    def _random_goal(self) -> np.ndarray:
        here = self.world.pose[:2]
        for _ in range(50):
            xy = self.planner.sample_free(self.rng)
            d = self.planner.geodesic_distance(here, xy)
            if 2.0 <= d <= 10.0:
                break
        path = self.planner.shortest_path(here, xy)
        yaw = math.atan2(*(path[-1] - path[-2])[::-1]) if len(path) > 1 else float(self.rng.uniform(-np.pi, np.pi))
        return np.array([xy[0], xy[1], yaw])

    def _start_episode(self, goal: np.ndarray) -> None:
        self._cancel_episode()
        start = self.world.pose
        goal_image = self.world.render_goal(goal)
        geodesic = self.planner.geodesic_distance(start[:2], goal[:2])
        self.episode = Episode(start, goal, goal_image, geodesic, trail=[(float(start[0]), float(start[1]))])
        self._episode_id += 1
        self._next_step_t = 0.0
        f = self.frame
        f.goal_image, f.goal_pose, f.goal_version = goal_image, goal.copy(), f.goal_version + 1
        f.trail, f.trail_version = np.asarray(self.episode.trail), f.trail_version + 1
        f.status, f.message = "navigating", f"Goal set at ({goal[0]:.2f}, {goal[1]:.2f}) m, facing " \
                                             f"{math.degrees(goal[2]):.0f} deg; {geodesic:.2f} m to drive."
        self._clear_predictions()
        self._update_counters()
        self._bump_text()

    def _cancel_episode(self) -> None:
        self.episode = None
        self._awaiting = False  # a result still in flight carries an old episode id and is dropped

    def _clear_predictions(self) -> None:
        self.frame.pred_waypoints = self.frame.pred_global_path = None
        self.frame.readouts = {}
        self.frame.pred_version += 1

    def _snap_display(self, pose) -> None:
        self._seg = (np.asarray(pose, float).copy(), np.asarray(pose, float).copy(), time.monotonic(), 1.0)

    def _fail(self, message: str) -> None:
        """Stop the robot where it is (zero velocity) and show ``message``."""
        self._awaiting = False
        if self.episode is not None and self.episode.status == "navigating":
            self.episode.status = "error"
        self.frame.status = "error"
        self.frame.message = message
        self._snap_display(self.frame.robot_pose)
        self._bump_text()

    def _update_counters(self) -> None:
        ep, f = self.episode, self.frame
        f.steps, f.path_length, f.collisions = ep.steps, ep.path_length, ep.collisions
        f.geodesic = ep.geodesic
        f.spl = ep.spl if ep.status == "reached" else None

    def _handle_result(self, item, now: float) -> None:
        if isinstance(item, tuple):  # model (re)load finished
            what, name, msg = item
            if what == "loaded":
                self.frame.model, self.frame.notice = name, f"Model {name!r} loaded."
            else:
                self.frame.notice = f"Could not load model {name!r}: {msg}"
            self._bump_text()
            return
        ep = self.episode
        if ep is None or item.episode_id != self._episode_id or ep.status != "navigating":
            return  # a stale result (goal changed, reset) -> dropped
        self._awaiting = False
        if item.error is not None:
            self._fail(f"Policy error, robot stopped: {item.error}")
            return
        self._latencies.append(item.latency_s)
        self._step_stamps.append(now)
        out = item.output
        move = drive_step(self.world, out.waypoints, SPACING)
        after = self.world.pose
        ep.record_move(after, move)
        # smooth display: glide from where the robot is shown now to the new pose over about one step period
        period = 1.0 / self.stats()["policy_hz"] if self.stats()["policy_hz"] > 0 else 1.0 / self.step_hz
        self._seg = (self.frame.robot_pose.copy(), after, now, float(np.clip(period, 1.0 / self.step_hz, 1.0)))
        self._show_prediction(out, item.pose, after)
        self.frame.trail, self.frame.trail_version = np.asarray(ep.trail), self.frame.trail_version + 1
        self.frame.status = ep.status
        if move.collided:
            self.frame.message = "Bumped into something: the move stopped at the last free point."
        if ep.status != "navigating":
            self.frame.message = self._end_message(ep)
        self._update_counters()
        self._bump_text()

    def _end_message(self, ep: Episode) -> str:
        if ep.status == "reached":
            return (f"Reached the goal in {ep.steps} steps, {ep.path_length:.2f} m driven "
                    f"(shortest {ep.geodesic:.2f} m), SPL {ep.spl:.2f}.")
        if ep.status == "gave_up":
            return f"Gave up after {ep.steps} steps ({MAX_STEPS} is the limit)."
        return (f"Stuck: less than {STUCK_DISTANCE} m of progress in the last {STUCK_WINDOW} steps "
                f"({ep.collisions} collisions).")

    def _show_prediction(self, out: StepOutput, obs_pose: np.ndarray, now_pose: np.ndarray) -> None:
        f, ep = self.frame, self.episode
        f.pred_waypoints = robot_to_world(obs_pose, np.asarray(out.waypoints, float))
        f.pred_global_path = None if out.global_path is None else robot_to_world(obs_pose, np.asarray(out.global_path,
                                                                                                       float))
        f.pred_version += 1
        true_rel = world_to_robot(obs_pose, ep.goal[None])[0]
        true_dist = self.planner.geodesic_distance(obs_pose[:2], ep.goal[:2])
        f.readouts = {
            "pred_distance": None if out.distance is None else float(out.distance),
            "true_distance": float(true_dist),
            "pred_relative_pose": None if out.relative_pose is None else [float(v) for v in out.relative_pose],
            "true_relative_pose": [float(v) for v in true_rel],
        }
