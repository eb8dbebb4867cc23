"""The web demo's simulation: one thread owns PyBullet, one worker thread runs the policy.

Threads and who owns what:

- the **simulation thread** (:class:`Simulation`) owns the :class:`~pignav_demo.robot.World` (PyBullet holds
  the GIL while it renders). It drains a command queue (goals from clicks, reset, pause, speed, model),
  renders observations and goal images, applies each policy step to the world (collision-checked) and, up to
  60 times a second, hands a :class:`FrameState` to the view, with the robot's pose interpolated between
  policy steps so that the motion is smooth;
- the **policy worker** (:class:`PolicyWorker`) holds a latest-observation slot: the simulation thread puts
  ``(observation, goal image)`` there, the worker runs the policy (a :class:`~pignav_sdk.Policy`, or the
  benchmark's A* expert / random policy) and posts the :class:`~pignav_sdk.StepOutput` back. A step that raises stops
  the robot and reports the error; both threads keep running;
- viser's callbacks (in viser's threads) only call :meth:`Simulation.submit`.

Navigation stack (:mod:`pignav_demo.navstack`): in **topomap** mode the worker steps a
:class:`~pignav_sdk.TopoNavigator` over the scene's map instead of the bare policy. "Explore" drives the
exploration tour live in the simulation thread (a frame per tick or two), then the worker builds the map
(batched policy calls) or loads it from the cache (:func:`pignav_demo.explore.load_or_build_map`'s folder).
The **guard** is the benchmark runner's motion hook (:class:`~pignav_demo.navstack.GuardedMotion`), so it runs
in the simulation thread, which owns the lidar rays.

World frame: x east, y north, z up, metres; poses ``(x, y, yaw)``, yaw counter-clockwise radians.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import queue
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from pignav_sdk import TopoMap, TopoNavigator, list_pretrained
from pignav_sdk.checkpoint import describe_camera

from .benchmark import MAX_STEPS, STEP_M, BenchmarkError, Episode, EpisodeRunner, load_policy, policy_camera, spl
from .expert import Planner, robot_to_world, world_to_robot
from .explore import build_map, map_cache_path, plan_tour
from .navstack import MODES, GuardedMotion, navigator_config, policy_fingerprint
from .robot import World, wrap_angle
from .serve_goal import GoalPick, goal_from_click

log = logging.getLogger("pignav_demo.serve")

DEFAULT_MODEL = "pignav-sim-apt0"
REFERENCE_MODELS = ("oracle", "random")
STUCK_WINDOW = 15  # steps
STUCK_DISTANCE = 0.3  # metres: less net displacement than this over STUCK_WINDOW steps is "stuck"
TICK_HZ = 60.0
EXPLORE_FRAMES_PER_TICK = 2


class ModelSpecError(ValueError):
    """``--model`` names neither a bundled checkpoint, a checkpoint directory, nor a reference policy."""


# ---------------------------------------------------------------------------------------------------------
# Models: what --model / the model selector resolve to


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


def make_policy(spec: ModelSpec):
    """Load the policy for a resolved spec: a :class:`pignav_sdk.Policy`, or the benchmark's oracle / random
    reference policy (same ``step(obs, goal)`` interface)."""
    return load_policy(os.path.expanduser(spec.name) if spec.kind == "policy" else spec.name)


class _Precomputed:
    """Stands in for the policy inside the benchmark's :class:`EpisodeRunner`: the worker thread already ran
    the real policy, the runner only applies its output (so the demo moves by exactly the benchmark's rule)."""

    def __init__(self) -> None:
        self.output = None
        self.real = None  # the policy behind it, for reset()/begin_episode()

    def step(self, obs, goal):
        out, self.output = self.output, None
        return out

    def reset(self) -> None:
        if callable(getattr(self.real, "reset", None)):
            self.real.reset()

    def begin_episode(self, world, episode, planner=None) -> None:
        if callable(getattr(self.real, "begin_episode", None)):
            self.real.begin_episode(world, episode, planner)


def _is_stuck(trajectory: list) -> bool:
    if len(trajectory) <= STUCK_WINDOW:
        return False
    a, b = np.asarray(trajectory[-STUCK_WINDOW - 1])[:2], np.asarray(trajectory[-1])[:2]
    return bool(np.hypot(*(b - a)) < STUCK_DISTANCE)


# ---------------------------------------------------------------------------------------------------------
# The policy worker


@dataclass
class StepRequest:
    episode_id: int
    obs: np.ndarray
    goal_image: np.ndarray
    pose: np.ndarray  # where the observation was taken (world frame)
    mode: str = "direct"  # "topomap": step the navigator over the map instead of the bare policy


@dataclass
class StepResult:
    episode_id: int
    pose: np.ndarray
    output: Any  # a StepOutput (or the reference policies' look-alike)
    error: str | None
    latency_s: float


class PolicyWorker:
    """Runs the policy in its own thread on the latest request (an unserved older request is replaced)."""

    def __init__(self, policy, name: str) -> None:
        self.policy, self.name = policy, name
        self._cond = threading.Condition()
        self._request: StepRequest | None = None
        self._load: ModelSpec | None = None
        self._results: queue.Queue = queue.Queue()
        self._map_job: tuple | None = None
        self.topomap = None
        self._navigator = None
        self._nav_episode = -1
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

    def load(self, spec: ModelSpec) -> None:
        """Switch policies in the worker thread (loading a checkpoint does not stall the simulation)."""
        with self._cond:
            self._load = spec
            self._cond.notify_all()

    def build_map(self, path, frames=None, poses=None) -> None:
        """Load the map cached at ``path`` (``frames=None``), or build it from a tour's frames and poses with
        the current policy and save it there; in the worker thread. Posts ``("map", topomap, message)`` or
        ``("map_failed", None, message)``."""
        with self._cond:
            self._map_job = (path, frames, poses)
            self._cond.notify_all()

    @property
    def has_navigator(self) -> bool:
        """A map is loaded and the current policy can navigate through it."""
        return self._navigator is not None

    def _wrap(self) -> None:
        ok = self.topomap is not None and callable(getattr(self.policy, "step_batch", None))
        self._navigator = TopoNavigator(self.policy, self.topomap, navigator_config()) if ok else None
        self._nav_episode = -1

    def _run_map_job(self, job) -> None:
        path, frames, poses = job
        t0 = time.perf_counter()
        try:
            if frames is None:
                topomap, how = TopoMap.load(path), f"loaded from the cache {path}"
            else:
                topomap = build_map(frames, poses, self.policy)
                topomap.save(path, overwrite=True)
                how = f"built in {time.perf_counter() - t0:.1f} s with {topomap.info['policy_calls']} batched calls"
            self.topomap = topomap
            self._wrap()
            self._results.put(("map", topomap, how))
        except Exception as e:  # a failed build must not take the demo down
            log.error("map build failed:\n%s", traceback.format_exc())
            self._results.put(("map_failed", None, f"{type(e).__name__}: {e}"))

    def poll(self):
        """The next finished item (a :class:`StepResult`, or ``("loaded"|"load_failed"|"map"|"map_failed", ...)``)."""
        try:
            return self._results.get_nowait()
        except queue.Empty:
            return None

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._stop and self._request is None and self._load is None and self._map_job is None:
                    self._cond.wait()
                if self._stop:
                    return
                spec, self._load = self._load, None
                job, req = None, None
                if spec is None:
                    job, self._map_job = self._map_job, None
                if spec is None and job is None:
                    req, self._request = self._request, None
            if job is not None:
                self._run_map_job(job)
                continue
            if spec is not None:
                try:
                    policy = make_policy(spec)
                    self.policy, self.name = policy, spec.name
                    self._wrap()
                    self._results.put(("loaded", spec.name, ""))
                except Exception as e:  # a broken checkpoint must not take the demo down
                    self._results.put(("load_failed", spec.name, f"{type(e).__name__}: {e}"))
                continue
            t0 = time.perf_counter()
            try:
                actor = self.policy
                if req.mode == "topomap":
                    if self._navigator is None:
                        raise RuntimeError("topomap mode: no map for this model (press Explore; the oracle and "
                                           "random policies cannot use a map)")
                    if req.episode_id != self._nav_episode:  # a new goal: the navigator starts afresh
                        self._navigator.reset()
                        self._nav_episode = req.episode_id
                    actor = self._navigator
                out = actor.step(req.obs, req.goal_image)
                _check_output(out)
                res = StepResult(req.episode_id, req.pose, out, None, time.perf_counter() - t0)
            except Exception as e:
                log.error("policy step failed:\n%s", traceback.format_exc())
                res = StepResult(req.episode_id, req.pose, None, f"{type(e).__name__}: {e}", time.perf_counter() - t0)
            self._results.put(res)


def _check_output(out) -> None:
    wps = getattr(out, "waypoints", None)
    if wps is None:
        raise TypeError(f"the policy returned {type(out).__name__}, expected a pignav_sdk.StepOutput")
    wps = np.asarray(wps)
    if wps.ndim != 2 or wps.shape[1] != 3 or not np.all(np.isfinite(wps)):
        raise ValueError(f"the policy returned waypoints of shape {wps.shape} (expected (N, 3), finite)")


# ---------------------------------------------------------------------------------------------------------
# What the view draws


@dataclass
class FrameState:
    """Everything the page shows, as of one tick. ``*_version`` counters change when that part changed."""

    t: float = 0.0
    robot_pose: np.ndarray = field(default_factory=lambda: np.zeros(3))  # displayed (interpolated)
    status: str = "idle"  # idle / navigating / reached / gave_up / stuck / error / exploring / building_map
    mode: str = "direct"  # direct / topomap
    guard: bool = False
    nav_text: str = ""  # the navigator's plan and the guard's last decision, one line each
    paused: bool = False
    model: str = ""
    notice: str = ""  # banner: no trained model bundled, model switch results
    message: str = ""  # goal set, refused click, episode result, error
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
    graph_nodes: np.ndarray | None = None  # (N, 3) world xyz of the map's nodes
    graph_edges: dict = field(default_factory=dict)  # kind -> (M, 2, 3) segments
    graph_version: int = 0
    plan_points: np.ndarray | None = None  # (K, 3) world xyz of the planned node path
    plan_current: np.ndarray | None = None  # (3,) the node the robot is localised at
    plan_subgoal: np.ndarray | None = None  # (3,) the node the policy drives toward (None: the goal image)
    plan_version: int = 0
    steps: int = 0
    path_length: float = 0.0
    collisions: int = 0
    spl: float | None = None
    geodesic: float | None = None
    policy_hz: float = 0.0
    pose_hz: float = 0.0
    latency_ms: float = 0.0
    episodes: int = 0  # episodes started so far
    camera: Any = None  # the CameraConfig rendered (changes with a model trained on another camera)
    camera_version: int = 0


class View(Protocol):
    def push(self, frame: FrameState) -> None: ...


def _mean_rate(stamps, gap: float = 0.5) -> float:
    """Mean rate (Hz) over the intervals shorter than ``gap`` seconds (pauses between episodes left out)."""
    dt = np.diff(np.asarray(stamps)) if len(stamps) > 2 else np.zeros(0)
    dt = dt[(dt > 0) & (dt < gap)]
    return float(1.0 / dt.mean()) if len(dt) else 0.0


def _rate(stamps, last: int | None = None) -> float:
    """Median rate (Hz) of a sequence of timestamps (seconds): 1 / the median interval (of the ``last`` ones)."""
    if len(stamps) < 3:
        return 0.0
    if last is not None and len(stamps) > last:
        stamps = list(itertools.islice(stamps, len(stamps) - last, None))
    dt = np.diff(np.asarray(stamps))
    dt = dt[dt > 0]
    return float(1.0 / np.median(dt)) if len(dt) else 0.0


class Simulation:
    """The simulation thread; see the module docstring.

    Args:
        world: the PyBullet world (after :meth:`start`, only the simulation thread touches it).
        policy: anything with ``step(obs, goal) -> StepOutput`` (a :class:`pignav_sdk.Policy`, or the
            benchmark's oracle / random policy).
        model: the policy's name for the page.
        view: receives a :class:`FrameState` every tick (``None``: nobody watches).
        step_hz: at most this many policy steps per second (the "speed" control).
        start_pose: where "reset robot" puts the robot (default: a free point near the corridor's middle).
        notice: a banner to show (e.g. that no trained model is bundled).
        guard: start with the guard on (the "guard" command switches it).
    """

    def __init__(self, world: World, policy, *, model: str = "", view: View | None = None, step_hz: float = 10.0,
                 start_pose=None, notice: str = "", seed: int = 0, tick_hz: float = TICK_HZ,
                 map_dir=None, guard: bool = False, camera_overrides: dict | None = None) -> None:
        self.world = world
        #: --camera-* options given to serve (policy_camera's keywords): they apply to every model switched to
        self.camera_overrides = dict(camera_overrides or {})
        self.planner = Planner(world.grid)
        self.worker = PolicyWorker(policy, model)
        self.mode = "direct"
        self.map_dir = map_dir
        self.guarded = GuardedMotion()
        self._explore: dict | None = None  # the tour being driven: tour, next index, frames, cache path
        self._tour = None
        self._stand_in = _Precomputed()
        self.runner = EpisodeRunner(world, self._stand_in, planner=self.planner, max_steps=MAX_STEPS, step_m=STEP_M)
        self.view = view
        self.step_hz = float(step_hz)
        self.tick_hz = float(tick_hz)
        self.rng = np.random.default_rng(seed)
        self._commands: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pignav-sim", daemon=True)
        self.start_pose = np.asarray(start_pose if start_pose is not None else self._default_start(), float)
        world.set_pose(self.start_pose)
        self.status = "idle"
        self._episode: Episode | None = None
        self._episode_id = 0
        self._awaiting = False
        self._next_step_t = 0.0
        self._seg = (self.start_pose.copy(), self.start_pose.copy(), 0.0, 1.0)  # from, to, t0, duration
        self._step_stamps: deque = deque(maxlen=5000)
        self._pose_stamps: deque = deque(maxlen=20000)
        self._latencies: deque = deque(maxlen=5000)
        self._tick_costs: deque = deque(maxlen=20000)
        self._rates_t = 0.0
        self.frame = FrameState(robot_pose=self.start_pose.copy(), model=model, notice=notice, guard=bool(guard),
                                camera=world.camera)
        if guard:
            self.runner.motion = self.guarded
        self.frame.trail = np.asarray([self.start_pose[:2]])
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
        direction[, reply]), ``goal`` (pose), ``random_goal``, ``reset``, ``pause`` (paused), ``speed``
        (step_hz), ``model`` (name), ``mode`` (mode: direct / topomap), ``guard`` (on), ``explore``."""
        self._commands.put((kind, args))

    def stats(self) -> dict:
        """Rates so far (1 / median interval, and 1 / mean interval without pauses): policy steps/s and pose
        updates/s while moving; median inference and tick ms."""
        med = lambda d: 1000 * float(np.median(d)) if d else 0.0  # noqa: E731
        return {"policy_hz": _rate(self._step_stamps), "pose_hz": _rate(self._pose_stamps),
                "policy_hz_mean": _mean_rate(self._step_stamps, 2.0), "pose_hz_mean": _mean_rate(self._pose_stamps),
                "latency_ms": med(self._latencies), "tick_ms": med(self._tick_costs),
                "policy_samples": len(self._step_stamps), "pose_samples": len(self._pose_stamps)}

    def reset_stats(self) -> None:
        for d in (self._step_stamps, self._pose_stamps, self._latencies, self._tick_costs):
            d.clear()

    def snapshot(self) -> FrameState:
        """A shallow copy of the current frame state (for tests and scripts)."""
        return replace(self.frame)

    # ------------------------------------------------------------------------------------------ the loop
    def _default_start(self) -> np.ndarray:
        desc = self.world.scene.description
        corridor = next((r for r in desc.rooms if r.kind == "corridor"), desc.rooms[0])
        x0, y0, x1, y1 = corridor.rect
        r, c = self.planner.snap((x0 + x1) / 2, (y0 + y1) / 2)
        x, y = self.world.grid.cell_to_world(r, c)
        return np.array([float(x), float(y), 0.0])

    def _run(self) -> None:
        period = 1.0 / self.tick_hz
        while not self._stop.is_set():
            t0 = time.monotonic()
            try:
                self._tick(t0)
            except Exception as e:  # keep serving whatever happens in one tick
                self.error_count += 1
                log.error("simulation tick failed:\n%s", traceback.format_exc())
                self._fail(f"Simulation error, robot stopped: {type(e).__name__}: {e}")
            if self.view is not None:
                try:
                    self.view.push(self.frame)
                except Exception:
                    log.error("view update failed:\n%s", traceback.format_exc())
            self._tick_costs.append(time.monotonic() - t0)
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
        if (self.status == "navigating" and not self.frame.paused and not self._awaiting
                and now >= self._next_step_t):
            pose = self.world.pose
            obs = self.world.render()
            self.frame.obs_image, self.frame.obs_version = obs, self.frame.obs_version + 1
            self.worker.submit(StepRequest(self._episode_id, obs, self.runner.goal_image, pose, self.mode))
            self._awaiting = True
            self._next_step_t = now + 1.0 / max(self.step_hz, 1e-3)
        elif self.status == "exploring" and not self.frame.paused:
            self._explore_tick()
        # the displayed pose glides between policy steps
        p_from, p_to, t_start, dur = self._seg
        a = min(1.0, max(0.0, (now - t_start) / dur))
        delta = np.array([p_to[0] - p_from[0], p_to[1] - p_from[1], float(wrap_angle(p_to[2] - p_from[2]))])
        shown = p_from + a * delta
        if np.any(np.abs(shown - self.frame.robot_pose) > 1e-6):
            self._pose_stamps.append(now)
        self.frame.robot_pose = shown
        self.frame.t = now
        if now - self._rates_t > 0.5:  # the page's rate readout: recent medians, twice a second
            self._rates_t = now
            f = self.frame
            f.policy_hz, f.pose_hz = _rate(self._step_stamps, 50), _rate(self._pose_stamps, 200)
            f.latency_ms = 1000 * float(np.median(list(self._latencies)[-50:])) if self._latencies else 0.0

    # ------------------------------------------------------------------------------------------ commands
    def _say(self, message: str) -> None:
        self.frame.message = message
        self.frame.text_version += 1

    def _handle(self, kind: str, args: dict) -> None:
        if kind == "click":
            pick = goal_from_click(args["origin"], args["direction"], self.world.scene.description,
                                   self.planner.is_plannable)
            if isinstance(pick, GoalPick):
                self._start_episode(np.asarray(pick.pose, float))
            else:
                self._say(pick.message)
                if callable(args.get("reply")):
                    args["reply"](pick.message)
        elif kind == "goal":
            pose = np.asarray(args["pose"], float)
            if self.planner.is_plannable(pose[0], pose[1]):
                self._start_episode(pose)
            else:
                self._say(f"The robot cannot reach ({pose[0]:.2f}, {pose[1]:.2f}) m; pick open floor.")
        elif kind == "random_goal":
            self._start_episode(self._random_goal())
        elif kind == "reset":
            self._explore = None
            self._end_episode("idle")
            self.world.set_pose(self.start_pose)
            self._snap_display(self.start_pose)
            self.frame.trail, self.frame.trail_version = np.asarray([self.start_pose[:2]]), self.frame.trail_version + 1
            self.frame.goal_pose = None
            self.frame.goal_version += 1
            self._clear_predictions()
            self._say("Robot reset; click on the floor to set a goal.")
        elif kind == "pause":
            self.frame.paused = bool(args["paused"])
            self.frame.text_version += 1
        elif kind == "speed":
            self.step_hz = float(args["step_hz"])
        elif kind == "mode":
            self._set_mode(str(args["mode"]))
        elif kind == "guard":
            on = bool(args["on"])
            self.guarded.begin_episode(self.world, self._episode)  # a fresh progress history
            self.runner.motion = self.guarded if on else None
            self.frame.guard = on
            self._say(f"Guard {'on: stop / slow-down zones from the lidar, recoveries when stuck' if on else 'off'}.")
        elif kind == "explore":
            self._start_explore()
        elif kind == "model":
            try:
                spec = resolve_model(args["name"])
            except ModelSpecError as e:
                self.frame.notice = str(e)
            else:
                self.worker.load(spec)
                self.frame.notice = f"Loading model {spec.name!r}..."
            self.frame.text_version += 1
        else:
            raise ValueError(f"unknown command {kind!r}")

    def _random_goal(self) -> np.ndarray:
        here = self.world.pose[:2]
        for _ in range(50):
            xy = self.planner.sample_free(self.rng)
            if 2.0 <= self.planner.geodesic_distance(here, xy) <= 10.0:
                break
        path = self.planner.shortest_path(here, xy)
        d = path[-1] - path[-2] if len(path) > 1 else np.array([1.0, 0.0])
        return np.array([xy[0], xy[1], math.atan2(d[1], d[0])])  # facing the way a robot would arrive

    # ------------------------------------------------------------------------------------------ map and mode
    def _set_mode(self, mode: str) -> None:
        if mode not in MODES:
            self._say(f"Unknown mode {mode!r}; choose one of {', '.join(MODES)}.")
            return
        self.mode = self.frame.mode = mode
        if self.status == "navigating":  # the new mode applies from the next goal
            self._end_episode("idle")
        if mode == "topomap" and self.worker.topomap is None and self._explore is None:
            self._start_explore()
        else:
            self._say(f"Mode {mode}: click on the floor to set a goal.")
        self._clear_plan()

    def _start_explore(self) -> None:
        if self.status in ("exploring", "building_map"):
            self._say("Already exploring: the map is on its way.")
            return
        policy = self.worker.policy
        if not callable(getattr(policy, "step_batch", None)):
            self._say(f"Explore builds the map with a PIG-Nav checkpoint; model {self.frame.model!r} has none "
                      "(choose a checkpoint in the Model selector).")
            return
        if self.status == "navigating":
            self._end_episode("idle")
        path = map_cache_path(self.world, policy_fingerprint(policy), self.map_dir)
        self._clear_predictions()
        if (path / "graph.json").is_file():
            self.status = self.frame.status = "building_map"
            self.worker.build_map(path)
            self._say("Loading the cached map of this scene and model...")
            return
        if self._tour is None:  # deterministic per scene: plan it once
            self._tour = plan_tour(self.world, self.planner)
        tour = self._tour
        self._explore = {"tour": tour, "i": 0, "frames": [], "path": path}
        self.status = self.frame.status = "exploring"
        self.frame.trail, self.frame.trail_version = np.zeros((0, 2)), self.frame.trail_version + 1
        self._say(f"Exploring: driving the tour ({len(tour.poses)} frames, {tour.length:.0f} m, every room), "
                  "then building the map.")

    def _explore_tick(self) -> None:
        ex, f = self._explore, self.frame
        poses = ex["tour"].poses
        for _ in range(EXPLORE_FRAMES_PER_TICK):
            if ex["i"] >= len(poses):
                break
            pose = poses[ex["i"]]
            self.world.set_pose(pose, check=False)
            ex["frames"].append(self.world.render())
            ex["i"] += 1
        f.obs_image, f.obs_version = ex["frames"][-1], f.obs_version + 1
        self._snap_display(self.world.pose)
        f.trail, f.trail_version = poses[: ex["i"], :2], f.trail_version + 1
        if ex["i"] >= len(poses):
            self._explore = None
            self.status = self.frame.status = "building_map"
            self.worker.build_map(ex["path"], ex["frames"], poses)
            self._say(f"Tour done ({len(poses)} frames): building the map (batched policy calls)...")
        elif ex["i"] % 40 < EXPLORE_FRAMES_PER_TICK:
            self._say(f"Exploring: frame {ex['i']}/{len(poses)}.")

    def _show_map(self, topomap, how: str) -> None:
        f = self.frame
        P = topomap.poses
        f.graph_nodes = np.concatenate([P[:, :2], np.full((len(P), 1), 0.12)], 1).astype(np.float32)
        f.graph_edges = {}
        for kind in ("consecutive", "closure"):
            segs = [(f.graph_nodes[e.a], f.graph_nodes[e.b]) for e in topomap.edges if e.kind == kind]
            f.graph_edges[kind] = np.asarray(segs, np.float32).reshape(-1, 2, 3)
        f.graph_version += 1
        self.status = f.status = "idle"
        f.text_version += 1
        n_links = sum(e.kind == "closure" and e.evidence.get("rule") == "odometry" for e in topomap.edges)
        n_cl = len(f.graph_edges["closure"]) - n_links
        hint = "click on the floor to reach a goal through it." if self.mode == "topomap" else \
            "choose Mode topomap to navigate through it."
        self._say(f"Map ready: {len(topomap)} nodes, {n_cl} loop closures and {n_links} odometry links ({how}); {hint}")

    def _clear_plan(self) -> None:
        f = self.frame
        f.plan_points = f.plan_current = f.plan_subgoal = None
        f.nav_text = ""
        f.plan_version += 1
        f.text_version += 1

    def _camera_for(self, policy) -> None:
        """Render the camera `policy` was trained with (its checkpoint's record; the standard camera for one
        without), with serve's --camera-* options on top, as serve does at start; says so in the notice."""
        try:
            camera, warnings = policy_camera(policy, self.world.camera.image_size, **self.camera_overrides)
        except BenchmarkError as e:
            self.frame.notice += f" Camera unchanged: {e}"
            return
        for w in warnings:
            log.warning(w)
        if camera == self.world.camera:
            return
        self.world.set_camera(camera)
        f = self.frame
        if self._episode is not None:  # the goal image as this camera sees it
            self.runner.goal_image = self.world.render_goal(self._episode.goal)
            f.goal_image, f.goal_version = self.runner.goal_image, f.goal_version + 1
        recorded = (getattr(policy, "provenance", None) or {}).get("camera")
        which = ("the one this model was trained with" if recorded
                 else "the robot's standard camera: this model records none")
        f.notice += f" Camera now {describe_camera(camera.mount())} ({which})."
        f.camera, f.camera_version = camera, f.camera_version + 1  # last: a reader sees the switch complete

    def _start_episode(self, goal: np.ndarray) -> None:
        if self.status in ("exploring", "building_map"):
            self._say("Exploring: wait for the map, then set a goal.")
            return
        if self.mode == "topomap" and not self.worker.has_navigator:
            self._say("Topomap mode needs a map for this model: press Explore (a PIG-Nav checkpoint builds it).")
            return
        start = self.world.pose
        try:
            path = self.planner.shortest_path(start[:2], goal[:2])
        except Exception as e:  # e.g. unreachable from where the robot is
            self._say(f"No path from the robot to that goal ({e}); pick another one or reset the robot.")
            return
        self._episode_id += 1
        self._awaiting = False  # a result still in flight carries the old episode id and is dropped
        self._stand_in.real = self.worker.policy
        self._episode = Episode(self.world.scene.seed, "demo", self._episode_id, tuple(start), tuple(goal),
                                float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()), path)
        goal_image = self.runner.reset(self._episode)  # places the robot (where it is) and renders the goal
        self._next_step_t = 0.0
        self.status = "navigating"
        f = self.frame
        f.episodes += 1
        f.status = "navigating"
        f.goal_image, f.goal_pose, f.goal_version = goal_image, goal.copy(), f.goal_version + 1
        f.trail, f.trail_version = np.asarray([start[:2]]), f.trail_version + 1
        self._clear_predictions()
        self._clear_plan()
        self._update_counters()
        self._say(f"Goal set at ({goal[0]:.2f}, {goal[1]:.2f}) m facing {math.degrees(goal[2]):.0f} deg; "
                  f"shortest path {self._episode.geodesic:.2f} m.")
        if self.runner.done:  # already within the success radius
            self._finish()

    def _end_episode(self, status: str) -> None:
        self.status = status
        self.frame.status = status
        self._awaiting = False
        self.frame.text_version += 1

    def _clear_predictions(self) -> None:
        self.frame.pred_waypoints = self.frame.pred_global_path = None
        self.frame.readouts = {}
        self.frame.pred_version += 1

    def _snap_display(self, pose) -> None:
        p = np.asarray(pose, float).copy()
        self._seg = (p, p.copy(), time.monotonic(), 1.0)

    def _fail(self, message: str) -> None:
        """Stop the robot where it is (zero velocity) and show ``message``."""
        if self.status == "navigating":
            self._end_episode("error")
        self._snap_display(self.frame.robot_pose)
        self._say(message)

    def _update_counters(self) -> None:
        r, f = self.runner, self.frame
        f.steps, f.path_length, f.collisions = r.steps, r.path_length, r.collisions
        f.geodesic = self._episode.geodesic if self._episode is not None else None
        f.spl = spl(r.success, self._episode.geodesic, r.path_length) if r.success else None

    # ------------------------------------------------------------------------------------------ results
    def _handle_result(self, item, now: float) -> None:
        if isinstance(item, tuple):  # a model (re)load finished
            what, name, msg = item
            if what == "loaded":
                self.frame.model, self.frame.notice = name, f"Model {name!r} loaded."
                self._camera_for(self.worker.policy)
                if self.worker.topomap is not None:
                    self.frame.notice += " The map was built with the previous model: press Explore for this one's."
                if self._episode is not None:
                    self._stand_in.real = self.worker.policy
                    self._stand_in.begin_episode(self.world, self._episode, self.planner)
            elif what == "map":
                self._show_map(name, msg)
            elif what == "map_failed":
                self.status = self.frame.status = "idle"
                self._say(f"Could not build the map: {msg}")
            else:
                self.frame.notice = f"Could not load model {name!r}: {msg}"
            self.frame.text_version += 1
            return
        if item.episode_id != self._episode_id or self.status != "navigating":
            return  # stale (the goal changed, or the robot was reset)
        self._awaiting = False
        if item.error is not None:
            self._fail(f"Policy error, robot stopped: {item.error}")
            return
        self._latencies.append(item.latency_s)
        self._step_stamps.append(now)
        self._stand_in.output = item.output
        info = self.runner.step(obs=self.frame.obs_image)  # the benchmark's move rule, collision-checked
        after = self.world.pose
        rate = _rate(self._step_stamps, 20) or self.step_hz
        self._seg = (self.frame.robot_pose.copy(), after, now, float(np.clip(1.0 / rate, 1.0 / self.step_hz, 1.0)))
        self._show_prediction(item.output, item.pose)
        self._show_stack(item.output)
        self.frame.trail = np.asarray(self.runner.trajectory)[:, :2]
        self.frame.trail_version += 1
        self._update_counters()
        if info["collided"]:
            self._say("Bumped into something: the move stopped at the last free point.")
        if self.runner.done:
            self._finish()
        elif _is_stuck(self.runner.trajectory):
            self._end_episode("stuck")
            self._say(f"Stuck: less than {STUCK_DISTANCE} m of progress in the last {STUCK_WINDOW} steps "
                      f"({self.runner.collisions} collisions).")
        else:
            self.frame.text_version += 1

    def _finish(self) -> None:
        r = self.runner
        if r.success:
            self._end_episode("reached")
            self._say(f"Reached the goal in {r.steps} steps, {r.path_length:.2f} m driven (shortest "
                      f"{self._episode.geodesic:.2f} m), SPL {self.frame.spl:.2f}.")
        else:
            self._end_episode("gave_up")
            self._say(f"Gave up after {r.steps} steps ({MAX_STEPS} is the limit).")

    def _show_stack(self, out) -> None:
        """The navigator's plan (topomap mode) and the guard's decision of this step."""
        f, lines = self.frame, []
        state = getattr(out, "state", None)
        topomap = self.worker.topomap
        if state is not None and topomap is not None and f.graph_nodes is not None:
            f.plan_points = f.graph_nodes[list(state.path)]
            f.plan_current = f.graph_nodes[state.current_node]
            f.plan_subgoal = None if state.subgoal_node is None else f.graph_nodes[state.subgoal_node]
            f.plan_version += 1
            target = "the goal image" if state.subgoal_node is None else f"node {state.subgoal_node}"
            lines.append(f"map: at node {state.current_node} ({state.localisation}), driving to {target}; "
                         f"{state.nodes_left} nodes ({state.path_length:.1f} m) left to goal node {state.goal_node}"
                         + (f"; replanned: {state.replan_reason}" if state.replanned else ""))
        last = self.guarded.last if self.runner.motion is self.guarded else None
        if last is not None:
            lines.append(f"guard: **{last.mode}**: {last.reason}")
        f.nav_text = "  \n".join(lines)

    def _show_prediction(self, out, obs_pose: np.ndarray) -> None:
        f, goal = self.frame, np.asarray(self._episode.goal, float)
        f.pred_waypoints = robot_to_world(obs_pose, np.asarray(out.waypoints, float))
        gp = getattr(out, "global_path", None)
        f.pred_global_path = None if gp is None else robot_to_world(obs_pose, np.asarray(gp, float))
        f.pred_version += 1
        rel, dist = getattr(out, "relative_pose", None), getattr(out, "distance", None)
        f.readouts = {
            "pred_distance": None if dist is None else float(dist),
            "true_distance": float(self.planner.geodesic_distance(obs_pose[:2], goal[:2])),
            "pred_relative_pose": None if rel is None else [float(v) for v in rel],
            "true_relative_pose": [float(v) for v in world_to_robot(obs_pose, goal[None])[0]],
        }
