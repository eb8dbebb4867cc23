"""Image-goal navigation benchmark: success rate (SR) and SPL by difficulty level, in a simulated apartment.

Protocol (the paper's definitions; see docs/benchmark.md):

* Episodes ``(start pose, goal pose)`` are sampled deterministically from ``(scene, seed, level)`` so that the
  geodesic (shortest collision-free path) distance ``d`` falls in the level's bin: easy [2, 4) m,
  medium [4, 8) m, hard [8, 16) m. The start faces the first leg of the shortest path within +-90 deg; the
  goal faces along the last leg (+-17 deg), as a robot that just drove there would.
* Each step renders the observation, calls ``policy.step(obs, goal_image)`` and moves the robot along the
  predicted waypoints (robot frame) by at most ``step_m`` = 0.25 m. A move blocked by the world stops at
  the last free point and counts as a collision; the episode goes on.
* Success: the robot comes within 0.5 m of the goal position within 100 steps (the episode ends there).
  SPL = S * d / max(p, d), p the distance driven.

Any object with ``step(obs_rgb, goal_rgb) -> StepOutput-like`` (an object with ``waypoints`` (N, 3) in
metres/radians, robot frame) is a policy; optional ``reset()`` is called at each episode start, and
optional ``begin_episode(world, episode)`` gives privileged policies (the oracle) the world.
:class:`EpisodeRunner` runs one episode step by step (``reset(episode)`` then ``step()``), so a web demo
can drive it live.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from pignav_sdk.checkpoint import describe_camera

from .expert import Expert, Planner, PlanningError, path_length, robot_to_world, world_to_robot
from .robot import CameraConfig, World, WorldError, resolve_camera, wrap_angle

LEVELS: dict[str, tuple[float, float]] = {"easy": (2.0, 4.0), "medium": (4.0, 8.0), "hard": (8.0, 16.0)}
SUCCESS_RADIUS = 0.5  # m
MAX_STEPS = 100
STEP_M = 0.25  # m, the most the robot moves per policy step
DEFAULT_MODEL = "pignav-sim-apt0"
BUILTIN_POLICIES = ("oracle", "random")


class BenchmarkError(ValueError):
    """A user mistake in the benchmark's arguments (unknown level or model, bad episode count...)."""


@dataclass(frozen=True)
class Episode:
    """One navigation task. Poses are ``(x, y, yaw)`` world frame, metres / radians."""

    scene: int
    level: str
    index: int
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    geodesic: float  # m, length of the shortest path
    shortest_path: np.ndarray = field(repr=False, compare=False)  # (N, 2) metres

    def to_dict(self) -> dict:
        return {"scene": self.scene, "level": self.level, "index": self.index,
                "start": [round(v, 4) for v in self.start], "goal": [round(v, 4) for v in self.goal],
                "geodesic": round(self.geodesic, 4)}


def _check_level(level: str) -> None:
    if level not in LEVELS:
        raise BenchmarkError(f"unknown level {level!r}; expected one of {', '.join(LEVELS)} or 'all'")


def sample_episodes(planner: Planner, scene: int, level: str, n: int, seed: int = 0) -> list[Episode]:
    """``n`` episodes of ``level`` in the scene of ``planner``; a pure function of (scene, level, n, seed)."""
    _check_level(level)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(scene), list(LEVELS).index(level)]))
    return sample_range_episodes(planner, scene, *LEVELS[level], n, rng, level=level)


def sample_range_episodes(planner: Planner, scene: int, lo: float, hi: float, n: int, rng: np.random.Generator,
                          *, level: str = "range") -> list[Episode]:
    """``n`` episodes whose geodesic start-goal distance is in [lo, hi), posed as the benchmark poses them.

    A goal is drawn among the free cells, a start among the cells [lo, hi) from it by the shortest path; the
    start faces the path's first leg within +-90 deg and the goal image faces along its last leg (+-17 deg).
    ``level`` only names the episodes. Used by `sample_episodes` (the level bins) and by the open-loop checks
    of `pignav_demo.diagnose` (any range).
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise BenchmarkError(f"episodes must be a positive integer, got {n!r}")
    if not 0 <= lo < hi:
        raise BenchmarkError(f"need 0 <= lo < hi for the start-goal distance, got {lo}, {hi}")
    out: list[Episode] = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 200 * n:
            raise BenchmarkError(f"scene {scene} has too few {level} start/goal pairs ({len(out)} found)")
        goal = planner.sample_free(rng)
        fld = planner.distance_field(goal)
        cells = np.argwhere(np.isfinite(fld) & (fld >= lo) & (fld < hi * 1.05) & planner.free)
        if len(cells) == 0:
            continue
        r, c = cells[int(rng.integers(len(cells)))]
        sx, sy = planner.grid.cell_to_world(r, c)
        start = np.array([float(sx), float(sy)])
        path = planner.shortest_path(start, goal)
        d = path_length(path)
        if not lo <= d < hi or len(path) < 2:
            continue
        h0 = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0])
        h1 = math.atan2(path[-1, 1] - path[-2, 1], path[-1, 0] - path[-2, 0])
        syaw = float(wrap_angle(h0 + rng.uniform(-math.pi / 2, math.pi / 2)))
        gyaw = float(wrap_angle(h1 + rng.uniform(-0.3, 0.3)))
        out.append(Episode(int(scene), level, len(out), (float(start[0]), float(start[1]), syaw),
                           (float(goal[0]), float(goal[1]), gyaw), d, path))
    return out


def spl(success: bool, geodesic: float, driven: float) -> float:
    """Success weighted by path length for one episode: ``S * d / max(p, d)`` (0 when not successful)."""
    if not success:
        return 0.0
    return float(geodesic / max(driven, geodesic)) if geodesic > 0 else 1.0


@dataclass
class EpisodeResult:
    """Outcome of one episode (distances in metres)."""

    episode: Episode
    success: bool
    steps: int
    path_length: float
    collisions: int
    final_distance: float
    trajectory: np.ndarray  # (T, 3) world poses, start included

    @property
    def spl(self) -> float:
        return spl(self.success, self.episode.geodesic, self.path_length)

    def to_dict(self) -> dict:
        return {**self.episode.to_dict(), "success": bool(self.success), "spl": round(self.spl, 4),
                "steps": self.steps, "path_length": round(self.path_length, 4), "collisions": self.collisions,
                "final_distance": round(self.final_distance, 4),
                "trajectory": np.round(self.trajectory, 3).tolist()}


def summarize(results: list[EpisodeResult]) -> dict[str, dict]:
    """Per-level aggregates: ``{"easy": {"sr", "spl", "episodes", "collisions", "mean_steps"}, ...}``.

    ``collisions`` is the total number of blocked moves over the level's episodes.
    """
    levels: dict[str, dict] = {}
    for level in LEVELS:
        rs = [r for r in results if r.episode.level == level]
        if not rs:
            continue
        levels[level] = {
            "sr": round(float(np.mean([r.success for r in rs])), 4),
            "spl": round(float(np.mean([r.spl for r in rs])), 4),
            "episodes": len(rs),
            "collisions": int(sum(r.collisions for r in rs)),
            "mean_steps": round(float(np.mean([r.steps for r in rs])), 2),
        }
    return levels


# -------------------------------------------------------------------------------------------- policies
class OraclePolicy:
    """The shortest-path expert as a policy (privileged: it reads the robot's pose and the goal position)."""

    def __init__(self, spacing: float = STEP_M, n_waypoints: int = 10) -> None:
        self.spacing = spacing
        self.n_waypoints = n_waypoints
        self._world: World | None = None
        self._goal: np.ndarray | None = None
        self._expert: Expert | None = None

    def begin_episode(self, world: World, episode: Episode, planner: Planner | None = None) -> None:
        self._world = world
        self._goal = np.asarray(episode.goal, float)
        self._expert = Expert(planner or Planner(world.grid), spacing=self.spacing, n_waypoints=self.n_waypoints)

    def reset(self) -> None:
        pass

    def step(self, obs: np.ndarray, goal: np.ndarray) -> SimpleNamespace:
        if self._world is None:
            raise BenchmarkError("the oracle needs begin_episode(world, episode) before step()")
        pose = self._world.pose
        wps = self._expert.waypoints(pose, self._goal[:2])
        rel = world_to_robot(pose, self._goal[None])[0].astype(np.float32)
        dist = self._expert.planner.geodesic_distance(pose[:2], self._goal[:2])
        return SimpleNamespace(waypoints=wps, relative_pose=rel, distance=float(dist), global_path=wps)


class RandomPolicy:
    """Drives 0.25 m per step in a random direction within +-60 deg of its heading (seeded per episode)."""

    def __init__(self, seed: int = 0, spacing: float = STEP_M) -> None:
        self.seed = seed
        self.spacing = spacing
        self._rng = np.random.default_rng(seed)

    def begin_episode(self, world: World, episode: Episode, planner: Planner | None = None) -> None:
        self._rng = np.random.default_rng(np.random.SeedSequence([self.seed, episode.scene, episode.index,
                                                                  list(LEVELS).index(episode.level)]))

    def reset(self) -> None:
        pass

    def step(self, obs: np.ndarray, goal: np.ndarray) -> SimpleNamespace:
        th = float(self._rng.uniform(-math.pi / 3, math.pi / 3))
        k = np.arange(1, 11)[:, None]
        wps = np.concatenate([k * self.spacing * np.array([[math.cos(th), math.sin(th)]]),
                              np.full((10, 1), th)], 1).astype(np.float32)
        return SimpleNamespace(waypoints=wps, relative_pose=wps[-1], distance=float(10 * self.spacing),
                               global_path=wps)


def load_policy(name_or_dir: str | None):
    """``'oracle'``, ``'random'``, a bundled checkpoint name or a checkpoint directory -> a policy.

    Raises:
        BenchmarkError: when the model cannot be found; the message lists what is available.
    """
    name = DEFAULT_MODEL if name_or_dir is None else str(name_or_dir)
    if name == "oracle":
        return OraclePolicy()
    if name == "random":
        return RandomPolicy()
    try:
        from pignav_sdk import Policy
    except ImportError as exc:  # the SDK is a dependency of this package; say so if it is broken
        raise BenchmarkError(f"cannot load model {name!r}: pignav_sdk is not importable ({exc})") from None
    try:
        return Policy.from_pretrained(name)
    except Exception as exc:  # noqa: BLE001 - any failure to load becomes one clear message
        available = list(BUILTIN_POLICIES)
        try:
            from pignav_sdk import list_pretrained

            available += [str(n) for n in list_pretrained()]
        except Exception:  # noqa: BLE001
            pass
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BenchmarkError(f"cannot load model {name!r} ({first}); available: {', '.join(available)}, "
                             f"or a checkpoint directory") from None


def policy_camera(policy, image_size: int, *, hfov_deg: float | None = None, forward_m: float | None = None,
                  height_m: float | None = None,
                  options: str = "--image-size / --camera-hfov / --camera-forward / --camera-height",
                  ) -> tuple[CameraConfig, list[str]]:
    """The camera to render for `policy`: the one its checkpoint was trained with (``provenance["camera"]``,
    recorded by `pignav train` from its data), else the standard robot camera; the keyword arguments override it.
    Returns the camera and a warning per override that differs from the recorded camera
    (:func:`pignav_demo.robot.resolve_camera`). A bad camera raises `BenchmarkError` naming `options`, the
    caller's options that set it."""
    recorded = (getattr(policy, "provenance", None) or {}).get("camera")
    try:
        return resolve_camera(recorded, image_size, hfov_deg=hfov_deg, forward_m=forward_m, height_m=height_m)
    except WorldError as e:
        raise BenchmarkError(
            f"camera: {e} ({options})"
        ) from None


def cli_camera(policy, image_size: int, args) -> CameraConfig:
    """The camera a command renders for `policy` (None: no model, the standard camera): :func:`policy_camera` with
    the command's ``--camera-hfov`` / ``--camera-forward`` / ``--camera-height`` (absent options count as not
    given). Prints a warning per override that differs from the checkpoint's record; raises `BenchmarkError` on a
    bad camera."""
    camera, warnings = policy_camera(policy, image_size, hfov_deg=getattr(args, "camera_hfov", None),
                                     forward_m=getattr(args, "camera_forward", None),
                                     height_m=getattr(args, "camera_height", None),
                                     options=" / ".join(["--image-size"] * hasattr(args, "image_size")
                                                        + ["--camera-hfov", "--camera-forward", "--camera-height"]),
                                     )  # fmt: skip
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    return camera


# -------------------------------------------------------------------------------------------- runner
def waypoints_from(out) -> np.ndarray:
    """The (N, 3) float64 waypoints (x, y, yaw; metres, radians) of a policy's step output: a `PolicyOutput`, any
    object with `.waypoints`, or a dict with "waypoints"; a leading batch of one is dropped. Raises BenchmarkError
    for anything else, so custom policies get a readable message."""
    wps = getattr(out, "waypoints", None)
    if wps is None and isinstance(out, dict):
        wps = out.get("waypoints")
    if wps is None:
        raise BenchmarkError(f"policy.step must return an object with .waypoints (N, 3), got {type(out).__name__}")
    if hasattr(wps, "detach"):
        wps = wps.detach().cpu().numpy()
    wps = np.asarray(wps, np.float64)
    if wps.ndim == 3 and wps.shape[0] == 1:
        wps = wps[0]
    if wps.ndim != 2 or wps.shape[1] < 2:
        raise BenchmarkError(f"waypoints must have shape (N, 3) (x, y, yaw), got {wps.shape}")
    if wps.shape[1] == 2:
        wps = np.concatenate([wps, np.arctan2(wps[:, 1:2], wps[:, 0:1])], 1)
    return np.nan_to_num(wps[:, :3])


def step_targets(wps: np.ndarray, step_m: float) -> np.ndarray:
    """(K, 3) robot-frame poses ``(x, y, yaw)`` the runner drives through, in order, to move at most ``step_m``
    metres along the polyline (origin, waypoints...); the last one is where the step ends. The yaw turns
    linearly along each segment (a zero-length segment is a turn in place)."""
    pts = np.concatenate([np.zeros((1, 3)), wps], 0)
    budget, out = step_m, []
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        seg = float(np.hypot(*(b[:2] - a[:2])))
        frac = 1.0 if seg <= budget else budget / seg
        xy = a[:2] + frac * (b[:2] - a[:2])
        out.append([xy[0], xy[1], a[2] + frac * float(wrap_angle(b[2] - a[2]))])
        budget -= seg * frac
        if budget <= 1e-9:
            break
    return np.asarray(out, np.float64).reshape(-1, 3)


@dataclass(frozen=True)
class Move:
    """What a motion hook (``EpisodeRunner(motion=...)``) tells the runner to do in one step.

    Attributes:
        step_m: follow the waypoints for this many metres (the runner's usual rule, shortened), or
        relative: when set, ``(dx m, dy m, dyaw rad)`` in the robot frame: one straight collision-checked move
            instead of the waypoints (a guard's turn in place, back-up or rotation).
    """

    step_m: float
    relative: tuple[float, float, float] | None = None


class EpisodeRunner:
    """Runs episodes of one policy in one world, step by step or whole.

    Usage::

        runner = EpisodeRunner(world, policy)
        runner.reset(episode)            # places the robot, renders the goal image
        while not runner.done:
            info = runner.step()         # one policy call + one move of at most step_m metres
        result = runner.result()

    ``motion`` is an optional hook between the policy and the move (e.g. the guard of
    :class:`pignav_demo.navstack.GuardedMotion`): ``motion.begin_episode(world, episode)`` at each reset, and
    ``motion.move(world, waypoints, step_m, step) -> Move`` each step.
    ``slide=True`` (a diagnostic, not the benchmark's rule): blocked moves along the waypoints slide along the
    obstacle (:meth:`World.move_to`).
    """

    def __init__(self, world: World, policy, *, planner: Planner | None = None, max_steps: int = MAX_STEPS,
                 step_m: float = STEP_M, success_radius: float = SUCCESS_RADIUS, motion=None,
                 slide: bool = False) -> None:
        if not callable(getattr(policy, "step", None)):
            raise BenchmarkError(f"a policy needs a step(obs, goal) method; got {type(policy).__name__}")
        self.world = world
        self.policy = policy
        self.planner = planner or Planner(world.grid)
        self.max_steps = max_steps
        self.step_m = step_m
        self.success_radius = success_radius
        self.motion = motion
        self.slide = slide
        self.episode: Episode | None = None

    def reset(self, episode: Episode) -> np.ndarray:
        """Start ``episode``; returns the goal image (RGB uint8)."""
        self.episode = episode
        self.world.set_pose(episode.start, check=False)
        self.goal_image = self.world.render_goal(episode.goal)
        if callable(getattr(self.policy, "reset", None)):
            self.policy.reset()
        if callable(getattr(self.policy, "begin_episode", None)):
            self.policy.begin_episode(self.world, episode, self.planner)
        if self.motion is not None:
            self.motion.begin_episode(self.world, episode)
        self.steps = 0
        self.collisions = 0
        self.path_length = 0.0
        self.trajectory = [self.world.pose]
        self.success = self._at_goal()
        self.done = self.success
        self.last_output = None
        return self.goal_image

    def _at_goal(self) -> bool:
        g = np.asarray(self.episode.goal[:2])
        return bool(np.hypot(*(self.world.pose[:2] - g)) <= self.success_radius)

    def step(self, obs: np.ndarray | None = None) -> dict:
        """One policy step: render (unless ``obs`` is given), ``policy.step``, move. Returns a small dict
        ``{"pose", "collided", "moved", "done", "success", "output"}``."""
        if self.episode is None:
            raise BenchmarkError("call reset(episode) before step()")
        if self.done:
            return {"pose": self.world.pose, "collided": False, "moved": 0.0, "done": True,
                    "success": self.success, "output": self.last_output}
        obs = self.world.render() if obs is None else obs
        out = self.policy.step(obs, self.goal_image)
        self.last_output = out
        wps = waypoints_from(out)
        move = None if self.motion is None else self.motion.move(self.world, wps, self.step_m, self.steps)
        if move is not None and move.relative is not None:
            res = self.world.move_relative(*(float(v) for v in move.relative))
            moved, collided = res.distance, res.collided
        else:
            moved, collided = self._follow(wps, None if move is None else move.step_m)
        self.steps += 1
        self.path_length += moved
        self.collisions += int(collided)
        self.trajectory.append(self.world.pose)
        self.success = self._at_goal()
        self.done = self.success or self.steps >= self.max_steps
        return {"pose": self.world.pose, "collided": collided, "moved": moved, "done": self.done,
                "success": self.success, "output": out}

    def _follow(self, wps: np.ndarray, step_m: float | None = None) -> tuple[float, bool]:
        """Move along the polyline (current pose, waypoints...) by at most ``step_m`` (default: the runner's);
        (metres moved, blocked)."""
        pose = self.world.pose
        moved = 0.0
        for target in step_targets(wps, self.step_m if step_m is None else step_m):
            res = self.world.move_to(robot_to_world(pose, target[None])[0], slide=self.slide)
            moved += res.distance
            if res.collided:
                return moved, True
        return moved, False

    def result(self) -> EpisodeResult:
        """The finished (or current) episode's result."""
        g = np.asarray(self.episode.goal[:2])
        return EpisodeResult(self.episode, self.success, self.steps, self.path_length, self.collisions,
                             float(np.hypot(*(self.world.pose[:2] - g))), np.asarray(self.trajectory))

    def run(self, episode: Episode) -> EpisodeResult:
        """Run ``episode`` to the end."""
        self.reset(episode)
        while not self.done:
            self.step()
        return self.result()


# -------------------------------------------------------------------------------------------- evaluate
def evaluate(policy, *, scene: int = 0, levels=("easy", "medium", "hard"), episodes: int = 50, seed: int = 0,
             max_steps: int = MAX_STEPS, image_size: int = 96, plots_dir: str | None = None,
             progress: bool = True, world: World | None = None, mode: str = "direct", guard: bool | None = None,
             map_dir: str | None = None, model_name: str = "", slide: bool = False,
             camera: CameraConfig | None = None) -> dict:
    """Run the benchmark; returns ``{"levels": summarize(...), "episodes": [...], "config": {...}}``.

    ``mode`` / ``guard`` / ``map_dir``: the navigation stack around the policy (see
    :func:`pignav_demo.navstack.build_navstack`); ``config`` records them. ``slide``: the diagnostic motion
    rule of :class:`EpisodeRunner` (``config["blocked_move"]`` says which rule ran). ``camera``: the robot's
    camera (default: :func:`policy_camera`, the one the checkpoint was trained with, at ``image_size``);
    ignored when ``world`` is given (its camera is used).
    """
    from .navstack import build_navstack, episode_stats

    for lv in levels:
        _check_level(lv)
    own = world is None
    if own:
        world = World(scene, camera=camera or policy_camera(policy, image_size)[0])
    try:
        planner = Planner(world.grid)
        policy, motion, stack = build_navstack(policy, world, mode=mode, guard=guard, map_dir=map_dir,
                                               model_name=model_name, planner=planner, progress=progress)
        runner = EpisodeRunner(world, policy, planner=planner, max_steps=max_steps, motion=motion, slide=slide)
        eps = [e for lv in levels for e in sample_episodes(planner, scene, lv, episodes, seed)]
        from tqdm import tqdm

        results, extras = [], []
        for e in tqdm(eps, desc="eval", unit="ep", disable=not progress):
            r = runner.run(e)
            results.append(r)
            extras.append(episode_stats(policy, motion))
            if plots_dir:
                from .plots import plot_episode

                Path(plots_dir).mkdir(parents=True, exist_ok=True)
                plot_episode(world.scene, r, Path(plots_dir) / f"{e.level}_{e.index:03d}.png")
    finally:
        if own:
            world.close()
    rows = [{**r.to_dict(), **x} for r, x in zip(results, extras, strict=True)]
    return {"levels": summarize(results), "episodes": rows,
            "config": {"scene": scene, "seed": seed, "episodes_per_level": episodes, "max_steps": max_steps,
                       "step_m": STEP_M, "success_radius_m": SUCCESS_RADIUS,
                       "image_size": world.camera.image_size, "camera": world.camera.mount(),
                       "levels": {k: list(LEVELS[k]) for k in levels},
                       "blocked_move": "slide (diagnostic)" if slide else "stop", **stack}}


def format_table(levels: dict[str, dict]) -> str:
    """A plain-text table of :func:`summarize`'s output."""
    lines = [f"{'level':<8}{'episodes':>9}{'SR':>8}{'SPL':>8}{'collisions':>12}{'mean steps':>12}"]
    for lv, m in levels.items():
        lines.append(f"{lv:<8}{m['episodes']:>9}{m['sr']:>8.3f}{m['spl']:>8.3f}{m['collisions']:>12}"
                     f"{m['mean_steps']:>12.1f}")
    return "\n".join(lines)


def run_eval_cli(args) -> int:
    """``pignav-demo eval``: see ``pignav-demo eval --help``."""
    levels = list(LEVELS) if args.level == "all" else [args.level]
    if args.episodes < 1:
        raise BenchmarkError(f"--episodes must be >= 1, got {args.episodes}")
    policy = load_policy(args.model)
    size = args.image_size or CameraConfig().image_size  # the robot's camera; the SDK resizes
    camera = cli_camera(policy, size, args)
    mode = getattr(args, "mode", "direct")
    try:
        res = evaluate(policy, scene=args.scene, levels=levels, episodes=args.episodes, seed=args.seed,
                       max_steps=args.max_steps, image_size=size, plots_dir=args.plots, progress=not args.quiet,
                       mode=mode, guard=getattr(args, "guard", None), map_dir=getattr(args, "map_dir", None),
                       model_name=args.model or DEFAULT_MODEL, slide=getattr(args, "slide", False), camera=camera)
    except PlanningError as exc:
        raise BenchmarkError(str(exc)) from None
    res["config"]["model"] = args.model or DEFAULT_MODEL
    cal = getattr(policy, "distance_calibration", None)
    if cal is not None:  # the same weights score other maps with it: say so in the record
        res["config"]["distance_calibration"] = {"predicted": list(cal.predicted), "true": list(cal.true)}
    from .navstack import describe

    print(describe(res["config"]))
    if camera.mount() != CameraConfig().mount():
        print(f"camera: {describe_camera(camera.mount())} (not the standard robot camera)")
    if res["config"]["blocked_move"] != "stop":
        print("blocked moves SLIDE along obstacles (--slide): a diagnostic, not the benchmark's rule")
    print(format_table(res["levels"]))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    return 0
