"""Expert trajectories in the simulated apartments, written in the GNM / visualnav-transformer layout.

Output layout (``OUT`` is the ``--out`` folder)::

    OUT/dataset.json                     sidecar: generator version, scene seeds, camera, spacing, image size,
                                         seed, the list of trajectories (name, scene, frames, length_m)
    OUT/<traj>/0.jpg, 1.jpg, ...         RGB camera frames (JPEG, quality 95), one every `spacing` metres
    OUT/<traj>/traj_data.pkl             {"position": (T, 2) float64 metres, "yaw": (T,) float64 radians},
                                         world frame (x east, y north, yaw CCW from +x), pickle protocol 4
    OUT/<traj>/frames.npy                (T, S, S, 3) uint8 RGB, the *raw* renders (not JPEG-decoded), so a
                                         trainer can np.load(..., mmap_mode="r") instead of decoding JPEGs;
                                         frame i of the array is the image i.jpg was encoded from
                                         (omitted with ``--no-npy``)

While a run is in progress ``OUT/.progress/`` journals its options and finished jobs, so that ``resume``
(``--resume``) can finish a killed run (`pignav_demo.journal`); it is removed when ``dataset.json`` is written.

``<traj>`` is ``s<scene:04d>_t<index:05d>``. Trajectory k of scene s is generated from
``np.random.SeedSequence([seed, s, k])`` only, so the output does not depend on ``--workers`` and the same
arguments give the same files (JPEG bytes included, for the same OpenCV build).

Each trajectory drives the expert from a random free start to a random free goal 2-20 m away (geodesic).
Frames are ``spacing`` metres apart (the last may be closer). Not only perfect driving: the heading carries
small noise (``heading_noise_deg``), turns are rate-limited so a start that faces away recovers over a few
frames, about ``recovery_prob`` of the trajectories start perturbed (off the path, rotated, maybe near a
wall) and some drift off the path for a few frames at a random time and then recover.

Contact starts (``contact_prob`` > 0, ``--contact-prob P``): that share of the trajectories starts where a policy
that grazed an obstacle is left by a blocked move: at a tight spot of its route (a door jamb, a wall end, a
furniture corner within 0.4 m of the robot's outline), moved sideways until the robot's outline touches the
obstacle (then back by a gap drawn from [0, ``contact_gap``] metres), and turned so that the obstacle is 5-85
degrees off the heading, on the side of the route's direction (a move straight ahead would be blocked). The expert
drives from there, so the first frame is a contact state and its waypoints are the expert's way out (mostly
backing away from the obstacle). A robot pinned this way sees the same frame at every blocked try, and the
policy's rollouts reach only a few thousand such states; these cover every tight spot of the scene. Drawn from
``SeedSequence([seed, s, k, 11])``, so ``contact_prob`` 0 (the default) leaves the other trajectories unchanged;
a sidecar row says ``"contact_start": true`` for each.

Branches (``branches`` > 1, ``--branches K``): each of the ``trajectories`` tasks becomes a group of K
trajectories. The first is the task above; each further one leaves it at a random frame ``j`` and drives to a
*different* random goal, keeping up to ``branch_prefix`` frames of the shared route before ``j`` (the same
poses and the same rendered images). The same observation then appears with several futures, one per goal
image, so the waypoint head cannot learn "follow the route I am on" from the observation alone: only the goal
image says which way to turn. Without branches every frame of the data has exactly one future, and a model can
fit the waypoints while ignoring the goal (what `python -m pignav_demo.diagnose` measured on the first
checkpoints: lateral waypoint spread across goals of a few centimetres).
Group g's trajectories are named ``t<g*K>`` .. ``t<g*K + K-1>``; the first is generated exactly as without
branches from task index ``g``, branch b from ``SeedSequence([seed, scene, g, b])``.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from pignav_sdk.checkpoint import code_version

from . import journal
from .expert import Expert, Planner, PlanningError, check_clearance_options, path_length, resample
from .robot import CameraConfig, World, WorldError, wrap_angle

GENERATOR_VERSION = "pignav_demo.datagen/1"


class DatagenError(ValueError):
    """Bad data-generation arguments (output folder not empty, bad counts...)."""


@dataclass
class DatagenConfig:
    """Options of :func:`generate_dataset` (see the module docstring for the output layout).

    Attributes:
        scenes: scene seeds.
        trajectories: trajectories *per scene*.
        out: output folder (created; must be empty or absent).
        image_size: camera resolution, pixels (square).
        seed: base seed of the random choices.
        spacing: metres between frames (``metric_waypoint_spacing``).
        min_length_m, max_length_m: geodesic start-goal distance range, metres.
        max_frames: cap on frames per trajectory.
        heading_noise_deg: std of the heading noise, degrees.
        max_turn_deg: largest heading change between frames, degrees.
        recovery_prob: probability of a perturbed start, and (independently) of a drift-and-recover segment.
        recovery_angle_deg: ``(lo, hi)`` degrees: a perturbed start is rotated by an angle drawn uniformly from
            [lo, hi), to a random side, away from the route's first leg. None (the default): 0.6-1.6 rad (34-92
            degrees), mostly turned so far that the route is out of view. A range inside the camera's half field
            of view (``(5, 55)`` for the 120 degree camera) keeps the way ahead in view: the expert's first moves
            then turn toward what the robot can see.
        contact_prob: probability of a contact start (module docstring), instead of the plain or perturbed one.
        contact_gap: a contact start is this far from touching at most, metres (uniform from 0).
        write_npy: also write ``frames.npy`` per trajectory.
        workers: processes (PyBullet holds the GIL; one World per process).
        clearance_weight, preferred_clearance: the expert's clearance-keeping paths
            (:class:`pignav_demo.expert.Planner`; weight 0: shortest paths).
        camera_hfov_deg, camera_forward_m, camera_height_m: the robot camera's field of view and mounting
            (:class:`pignav_demo.robot.CameraConfig`; the defaults are the standard robot's). ``dataset.json``
            records the camera, and `pignav train` copies it into the checkpoints trained on the data.
    """

    scenes: list[int] = field(default_factory=lambda: [0])
    trajectories: int = 10
    out: str = "data/sim"
    image_size: int = 96
    seed: int = 0
    spacing: float = 0.25
    min_length_m: float = 2.0
    max_length_m: float = 20.0
    max_frames: int = 160
    heading_noise_deg: float = 3.0
    max_turn_deg: float = 40.0
    recovery_prob: float = 0.3
    recovery_angle_deg: tuple[float, float] | None = None
    contact_prob: float = 0.0
    contact_gap: float = 0.05
    write_npy: bool = True
    workers: int = 1
    jpeg_quality: int = 95
    branches: int = 1
    branch_prefix: int = 8
    clearance_weight: float = 0.0
    preferred_clearance: float = 0.3
    camera_hfov_deg: float = CameraConfig.hfov_deg
    camera_forward_m: float = CameraConfig.forward_m
    camera_height_m: float = CameraConfig.height_m

    @property
    def camera(self) -> CameraConfig:
        return CameraConfig(image_size=self.image_size, hfov_deg=self.camera_hfov_deg,
                            forward_m=self.camera_forward_m, height_m=self.camera_height_m)

    def validate(self) -> None:
        for s in self.scenes:
            if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                raise DatagenError(f"scene seeds must be non-negative integers, got {s!r}")
        if not self.scenes:
            raise DatagenError("give at least one scene seed")
        if self.trajectories < 1:
            raise DatagenError(f"trajectories must be >= 1, got {self.trajectories}")
        if self.workers < 1:
            raise DatagenError(f"workers must be >= 1, got {self.workers}")
        if not 0 < self.spacing <= 1.0:
            raise DatagenError(f"spacing must be in (0, 1] metres, got {self.spacing}")
        if not 0 < self.min_length_m < self.max_length_m:
            raise DatagenError("need 0 < min_length_m < max_length_m")
        if isinstance(self.max_frames, bool) or not isinstance(self.max_frames, int) or self.max_frames < 2:
            raise DatagenError(f"max_frames must be an integer >= 2, got {self.max_frames!r}")
        if not 0 <= self.recovery_prob <= 1:
            raise DatagenError(f"recovery_prob must be in [0, 1], got {self.recovery_prob!r}")
        if self.recovery_angle_deg is not None:
            ra = self.recovery_angle_deg
            ok = (isinstance(ra, (tuple, list)) and len(ra) == 2
                  and all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in ra))
            if not ok or not 0 <= ra[0] < ra[1] <= 180:
                raise DatagenError(f"recovery_angle_deg must be (lo, hi) degrees with 0 <= lo < hi <= 180, got {ra!r} "
                                   "(--recovery-angle LO HI)")
        if not 0 <= self.contact_prob <= 1:
            raise DatagenError(f"contact_prob must be in [0, 1], got {self.contact_prob!r}")
        if not 0 <= self.contact_gap <= 0.5:
            raise DatagenError(f"contact_gap must be in [0, 0.5] metres, got {self.contact_gap!r}")
        if isinstance(self.branches, bool) or not isinstance(self.branches, int) or self.branches < 1:
            raise DatagenError(f"branches must be an integer >= 1 (1: no branching), got {self.branches!r}")
        if isinstance(self.branch_prefix, bool) or not isinstance(self.branch_prefix, int) or self.branch_prefix < 0:
            raise DatagenError(f"branch_prefix must be an integer >= 0 (frames), got {self.branch_prefix!r}")
        _validate_clearance(self.clearance_weight, self.preferred_clearance)
        _validate_camera(self)


def _validate_camera(cfg) -> None:
    """The ``camera_*`` fields of a datagen / onpolicy config make a valid `CameraConfig`."""
    try:
        cfg.camera  # noqa: B018 (validates)
    except WorldError as e:
        raise DatagenError(f"camera: {e} (--image-size / --camera-hfov / --camera-forward / --camera-height)") from None


def _validate_clearance(weight, preferred) -> None:
    try:
        check_clearance_options(weight, preferred)
    except ValueError as e:
        raise DatagenError(str(e)) from None


@dataclass
class Trajectory:
    """One generated trajectory: world-frame poses and the frames rendered at them."""

    name: str
    scene: int
    positions: np.ndarray  # (T, 2) metres
    yaws: np.ndarray  # (T,) radians
    frames: np.ndarray  # (T, S, S, 3) uint8 RGB
    goal: np.ndarray  # (2,) metres
    perturbed_start: bool
    drift: bool
    contact_start: bool = False


def traj_name(scene: int, index: int) -> str:
    """Folder name of trajectory ``index`` of ``scene``."""
    return f"s{scene:04d}_t{index:05d}"


def _cells_at_distance(planner: Planner, origin, lo: float, hi: float) -> np.ndarray:
    """(K, 2) free grid cells whose path length from ``origin`` is in [lo, hi) (path lengths are symmetric)."""
    field_ = planner.distance_field(origin)
    return np.argwhere(np.isfinite(field_) & (field_ >= lo) & (field_ < hi) & planner.free)


def _random_point(planner: Planner, rng: np.random.Generator, cells: np.ndarray) -> np.ndarray:
    r, c = cells[int(rng.integers(len(cells)))]
    x, y = planner.grid.cell_to_world(r, c)
    return np.array([float(x), float(y)])


def _sample_task(planner: Planner, rng: np.random.Generator, lo: float, hi: float):
    for _ in range(200):
        goal = planner.sample_free(rng)
        cells = _cells_at_distance(planner, goal, lo, hi)
        if len(cells) == 0:
            continue
        return _random_point(planner, rng, cells), goal
    raise PlanningError("could not sample a start/goal pair in the requested distance range")


def generate_trajectory(world: World, planner: Planner, cfg: DatagenConfig, scene: int, index: int) -> Trajectory:
    """Drive one expert trajectory in ``world`` (deterministic for (cfg.seed, scene, index))."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, scene, index]))
    start, goal = _sample_task(planner, rng, cfg.min_length_m, cfg.max_length_m)
    path = planner.shortest_path(start, goal)
    heading = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0]) if len(path) > 1 else 0.0
    perturbed = bool(rng.uniform() < cfg.recovery_prob)
    yaw = heading + rng.normal(0.0, 0.3)
    contact = None
    if cfg.contact_prob > 0:  # its own stream: the other trajectories stay as without contact starts
        crng = np.random.default_rng(np.random.SeedSequence([cfg.seed, scene, index, 11]))
        if crng.uniform() < cfg.contact_prob:
            contact = contact_pose(world, path, crng, cfg.contact_gap)
    if contact is not None:
        perturbed = False
        start, yaw = contact[:2], float(contact[2])
    elif perturbed:  # off the path and rotated; keep it only where the robot fits
        lo, hi = (0.6, 1.6) if cfg.recovery_angle_deg is None else map(math.radians, cfg.recovery_angle_deg)
        yaw = heading + rng.choice([-1, 1]) * rng.uniform(lo, hi)
        for _ in range(10):
            cand = start + rng.uniform(-0.6, 0.6, size=2)
            if world.is_free(*cand):
                start = cand
                break
    world.set_pose((start[0], start[1], yaw), check=False)
    drift_at = int(rng.integers(3, 30)) if rng.uniform() < cfg.recovery_prob else -1
    positions, yaws, frames, drifted = drive_expert(world, planner, cfg, rng, goal, drift_at=drift_at)
    return Trajectory(traj_name(scene, index), scene, positions, yaws, frames, goal, perturbed, drifted,
                      contact is not None)


def contact_pose(world: World, path: np.ndarray, rng: np.random.Generator, max_gap: float = 0.0,
                 *, near_m: float = 0.4) -> np.ndarray | None:
    """A pose ``(x, y, yaw)`` touching an obstacle beside ``path`` (see "Contact starts" in the module
    docstring): at a point of the path within ``near_m`` of touching something, moved sideways until the
    robot's outline touches it (the last free point of a 1 cm walk, as a blocked move stops), back by a gap
    drawn from [0, max_gap], turned so the obstacle is 5-85 degrees off the heading on the route's side.
    None where the path has no such point."""
    grid, r = world.grid, world.robot_radius
    length = path_length(path)
    if len(path) < 2 or length < 0.2:
        return None
    pts = resample(path, np.arange(0.0, length, 0.05))
    near = np.flatnonzero(grid.clearance_at(pts[:, 0], pts[:, 1]) < r + near_m)
    near = near[near < len(pts) - 1]
    if len(near) == 0:
        return None
    i = int(near[rng.integers(len(near))])
    tangent = pts[i + 1] - pts[i]
    tangent /= max(float(np.hypot(*tangent)), 1e-9)
    steps = np.arange(1, int((near_m + 0.1) / 0.01) + 1) * 0.01
    for side in rng.permutation([-1.0, 1.0]):  # the nearer side first would bias it; try both, random order
        n = side * np.array([-tangent[1], tangent[0]])
        walk = pts[i] + steps[:, None] * n
        free = grid.clearance_at(walk[:, 0], walk[:, 1]) > r
        if free.all() or not free[0]:
            continue
        k = int(np.argmin(free))  # first blocked point; k - 1 is the last free one
        gap = float(rng.uniform(0.0, max_gap)) if max_gap > 0 else 0.0
        at = walk[max(0, k - 1 - int(round(gap / 0.01)))]  # free: every walk point before k is
        g = grid.clearance_gradient(at[0], at[1])  # the obstacle's direction: down the gradient
        toward = math.atan2(-g[1], -g[0]) if np.hypot(*g) > 0 else math.atan2(n[1], n[0])
        # the heading has the obstacle 5-85 deg to one side: the side that keeps it nearer the route's direction
        bearing = math.radians(float(rng.uniform(5.0, 85.0)))
        cands = [wrap_angle(toward - bearing), wrap_angle(toward + bearing)]
        route = math.atan2(tangent[1], tangent[0])
        yaw = min(cands, key=lambda a: abs(wrap_angle(a - route)))
        return np.array([float(at[0]), float(at[1]), float(yaw)])
    return None


def _sample_goal_from(planner: Planner, rng: np.random.Generator, start, lo: float, hi: float,
                      avoid=None, min_sep: float = 1.5) -> np.ndarray:
    """A free goal whose geodesic distance from ``start`` is in [lo, hi), at least ``min_sep`` from ``avoid``."""
    cells = _cells_at_distance(planner, start, lo, hi)
    for _ in range(50 if len(cells) else 0):
        goal = _random_point(planner, rng, cells)
        if avoid is None or np.hypot(*(goal - np.asarray(avoid)[:2])) >= min_sep:
            return goal
    raise PlanningError("could not sample a branch goal in the requested distance range")


def generate_branch(world: World, planner: Planner, cfg: DatagenConfig, base: Trajectory, scene: int, group: int,
                    branch: int) -> Trajectory:
    """Leave ``base`` at a random frame and drive to another goal (see "Branches" in the module docstring)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, scene, group, branch]))
    n = len(base.positions)
    j = int(rng.integers(0, max(1, n - 1)))
    p0 = max(0, j - cfg.branch_prefix)
    x, y = base.positions[j]
    goal = _sample_goal_from(planner, rng, (x, y), cfg.min_length_m, cfg.max_length_m, avoid=base.goal)
    world.set_pose((float(x), float(y), float(base.yaws[j])), check=False)
    positions, yaws, frames, drifted = drive_expert(world, planner, cfg, rng, goal, drift_at=-1)
    # frame 0 of the new drive is the base's frame j (same pose, same render): keep the base's copy
    name = traj_name(scene, group * cfg.branches + branch)
    return Trajectory(name, scene, np.concatenate([base.positions[p0:j], positions]),
                      np.concatenate([base.yaws[p0:j], yaws]), np.concatenate([base.frames[p0:j], frames]),
                      goal, False, drifted)


def drive_expert(world: World, planner: Planner, cfg: DatagenConfig, rng: np.random.Generator, goal,
                 *, drift_at: int = -1) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Drive the expert from the world's current pose to ``goal`` (x, y), rendering a frame per step.

    Heading noise, rate-limited turns and an optional drift-and-recover segment starting at frame
    ``drift_at`` (-1: none) as described in the module docstring. Returns (positions (T, 2) m,
    yaws (T,) rad, frames (T, S, S, 3) uint8, whether it drifted).
    """
    goal = np.asarray(goal, np.float64)[:2]
    expert = Expert(planner, spacing=cfg.spacing, n_waypoints=1)
    drift_left, drift_angle, drifted, stuck = 0, 0.0, False, 0
    max_turn = math.radians(cfg.max_turn_deg)
    noise = math.radians(cfg.heading_noise_deg)
    poses, frames = [], []
    for t in range(cfg.max_frames):
        pose = world.pose
        poses.append(pose)
        frames.append(world.render())
        if np.hypot(*(goal - pose[:2])) < 0.5 * cfg.spacing:
            break
        if t == drift_at:
            drift_left, drifted = int(rng.integers(3, 7)), True
            drift_angle = rng.choice([-1, 1]) * rng.uniform(0.4, 0.9)
        try:
            wp = expert.waypoints_world(pose, goal, n=1)[0]
        except PlanningError:
            break
        step = wp[:2] - pose[:2]
        dist = float(np.hypot(*step))
        direction = math.atan2(step[1], step[0]) if dist > 1e-6 else pose[2]
        if drift_left > 0:
            direction += drift_angle
            dist = cfg.spacing
            drift_left -= 1
        target_xy = pose[:2] + dist * np.array([math.cos(direction), math.sin(direction)])
        new_yaw = pose[2] + float(np.clip(wrap_angle(direction - pose[2]), -max_turn, max_turn))
        new_yaw += rng.normal(0.0, noise)
        res = world.move_to((target_xy[0], target_xy[1], new_yaw))
        if res.collided:
            drift_left = 0
            stuck = stuck + 1 if res.distance < 0.05 else 0
            if stuck >= 3:
                break
        else:
            stuck = 0
    positions = np.asarray(poses)[:, :2].astype(np.float64)
    yaws = np.asarray([float(wrap_angle(p[2])) for p in poses], np.float64)
    return positions, yaws, np.stack(frames), drifted


def write_trajectory(traj: Trajectory, out: Path, *, write_npy: bool = True, jpeg_quality: int = 95) -> None:
    """Write ``traj`` to ``out/<traj.name>/`` in the GNM layout (see the module docstring)."""
    d = out / traj.name
    d.mkdir(parents=True, exist_ok=True)
    for i, img in enumerate(traj.frames):
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        if not ok:
            raise DatagenError(f"could not encode frame {i} of {traj.name}")
        (d / f"{i}.jpg").write_bytes(buf.tobytes())
    with open(d / "traj_data.pkl", "wb") as f:
        pickle.dump({"position": traj.positions, "yaw": traj.yaws}, f, protocol=4)
    if write_npy:
        np.save(d / "frames.npy", np.ascontiguousarray(traj.frames, np.uint8))


# per-process cache: one World + Planner per scene
_WORLDS: dict[tuple, tuple[World, Planner]] = {}


def _world_for(scene: int, camera: CameraConfig,
               clearance: tuple[float, float] = (0.0, 0.3)) -> tuple[World, Planner]:  # fmt: skip
    key = (scene, camera, clearance)
    if key not in _WORLDS:
        for k in list(_WORLDS):  # keep one world per process
            _WORLDS.pop(k)[0].close()
        world = World(scene, camera=camera)
        _WORLDS[key] = (world, Planner(world.grid, clearance_weight=clearance[0], preferred_clearance=clearance[1]))
    return _WORLDS[key]


def _job(args: tuple[dict, int, int]) -> list[dict]:
    cfg_d, scene, index = args
    cfg = DatagenConfig(**cfg_d)
    world, planner = _world_for(scene, cfg.camera, (cfg.clearance_weight, cfg.preferred_clearance))
    base = generate_trajectory(world, planner, cfg, scene, index)
    if cfg.branches > 1:
        base.name = traj_name(scene, index * cfg.branches)
    trajs = [base]
    for b in range(1, cfg.branches):
        try:
            trajs.append(generate_branch(world, planner, cfg, base, scene, index, b))
        except PlanningError:
            continue  # a branch point with no goal in range: that group just has fewer branches
    out = []
    for k, traj in enumerate(trajs):
        write_trajectory(traj, Path(cfg.out), write_npy=cfg.write_npy, jpeg_quality=cfg.jpeg_quality)
        out.append({"name": traj.name, "scene": scene, "index": index, "frames": len(traj.positions),
                    "length_m": round(path_length(traj.positions), 4), "perturbed_start": traj.perturbed_start,
                    "drift": traj.drift, **({"branch": k} if cfg.branches > 1 else {}),
                    **({"contact_start": True} if traj.contact_start else {})})
    journal.record(cfg.out, job_key(scene, index), out)
    return out


def job_key(scene: int, index: int) -> str:
    """The journal's name for job ``index`` (a trajectory task, or a rollout) of ``scene``."""
    return f"s{scene:04d}_k{index:05d}"


def journal_options(cfg) -> dict:
    """What a resumed run must repeat: every option but the output folder and the worker count."""
    return {k: v for k, v in asdict(cfg).items() if k not in ("out", "workers")}


def start_journal(cfg, *, resume: bool, pattern: str, generator: str = GENERATOR_VERSION,
                  extra: dict | None = None):
    """`journal.start` for writer ``generator``'s config (plus ``extra`` options), its errors as
    :class:`DatagenError`; returns the finished jobs' rows by key, or None when ``cfg.out`` already holds the
    finished dataset."""
    try:
        done = journal.start(cfg.out, {**journal_options(cfg), **(extra or {})}, resume=resume, generator=generator)
    except journal.ResumeError as e:
        raise DatagenError(str(e)) from None
    if done is None:
        print(f"{cfg.out} is complete (dataset.json written with these options): nothing to do", file=sys.stderr)
        return None
    removed = journal.clean_unfinished(cfg.out, done, pattern)
    if resume and (done or removed):
        print(f"resuming {cfg.out}: {len(done)} jobs finished before, {removed} half-written trajectories removed",
              file=sys.stderr)
    return done


def split_finished(jobs: list[tuple], done: dict) -> tuple[list[dict], list[tuple]]:
    """The journal's rows of the jobs finished before (``done``, by :func:`job_key`) and the jobs left to run;
    a job is ``(config dict, scene, index)``."""
    rows = [r for j in jobs if (key := job_key(j[1], j[2])) in done for r in done[key]]
    return rows, [j for j in jobs if job_key(j[1], j[2]) not in done]


def generate_dataset(cfg: DatagenConfig, *, progress: bool = True, resume: bool = False) -> dict:
    """Generate and write the whole dataset described by ``cfg``; returns the sidecar dict.

    ``resume``: ``cfg.out`` may hold an interrupted run with the same options (`pignav_demo.journal`): its
    finished trajectories are kept and the rest generated, giving the files an uninterrupted run writes. A
    finished dataset with the same options is returned as it is.

    Raises:
        DatagenError: bad options; ``cfg.out`` exists and is not empty (without ``resume``); with ``resume``, it
            holds a run with other options or data this tool did not write.
    """
    cfg.validate()
    out = Path(cfg.out)
    done = start_journal(cfg, resume=resume, pattern=r"s\d{4,}_t\d{5,}")
    if done is None:
        return json.loads((out / "dataset.json").read_text())
    jobs = [(asdict(cfg), s, k) for s in cfg.scenes for k in range(cfg.trajectories)]
    bar = tqdm(total=len(jobs), desc="datagen", unit="traj", disable=not progress)
    results, jobs = split_finished(jobs, done)
    bar.update(bar.total - len(jobs))
    if cfg.workers == 1:
        for j in jobs:
            results.extend(_job(j))
            bar.update(1)
    else:
        with ProcessPoolExecutor(max_workers=cfg.workers) as pool:
            # jobs come in scene order, `trajectories` per scene: a chunk of at most that many keeps a worker on
            # one scene (one World per process, each scene built once on many-scene runs), and small chunks keep
            # the bar moving (results arrive a chunk at a time)
            chunk = max(1, min(cfg.trajectories, 64, len(jobs) // (4 * cfg.workers)))
            for r in pool.map(_job, jobs, chunksize=chunk):
                results.extend(r)
                bar.update(1)
    bar.close()
    results.sort(key=lambda r: r["name"])
    meta = write_dataset_json(out, cfg, results, trajectories_per_scene=cfg.trajectories, seed=cfg.seed)
    journal.finish(out)
    return meta


def write_dataset_json(out: Path, cfg, rows: list[dict], generator: str = GENERATOR_VERSION, **extra) -> dict:
    """Writes ``out/dataset.json``, the header every data writer shares, and returns it.

    ``cfg`` is the writer's config (a :class:`DatagenConfig` or an on-policy config: ``spacing``, ``image_size``,
    ``camera``, ``scenes``), ``rows`` its per-drive rows (``frames`` counted into ``num_frames``); ``extra`` adds the
    writer's own fields (the seed, the model it rolled out). ``code`` records the code that wrote it
    (`pignav_sdk.checkpoint.code_version`). Written through a temporary name: a kill leaves no
    half-written sidecar.
    """
    meta = {
        "generator": generator,
        "metric_waypoint_spacing": cfg.spacing,
        "image_size": cfg.image_size,
        "camera": cfg.camera.to_dict(),
        "scenes": list(cfg.scenes),
        "frame": "world: x east, y north, yaw CCW from +x (radians); positions in metres",
        "layout": "GNM: <traj>/<i>.jpg + <traj>/traj_data.pkl (+ <traj>/frames.npy uint8 (T,S,S,3) RGB)",
        "options": {k: v for k, v in asdict(cfg).items() if k not in ("out", "workers", "scenes")},
        "num_frames": int(sum(r["frames"] for r in rows)),
        "trajectories": rows,
        "code": code_version(),
        **extra,
    }
    journal.write_text_atomic(Path(out) / "dataset.json", json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return meta


def read_gnm_trajectory(folder: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Small GNM reader (for tests and tools): ``(position (T, 2), yaw (T,), [RGB uint8 frames])``.

    ``traj_data.pkl`` is read with a restricted unpickler that only rebuilds numpy arrays and dicts.
    """
    folder = Path(folder)
    data = _SafeUnpickler(open(folder / "traj_data.pkl", "rb")).load()
    pos, yaw = np.asarray(data["position"]), np.asarray(data["yaw"])
    frames = []
    for i in range(len(pos)):
        img = cv2.imread(str(folder / f"{i}.jpg"), cv2.IMREAD_COLOR)
        if img is None:
            raise DatagenError(f"{folder}: frame {i}.jpg is missing or unreadable")
        frames.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    return pos, yaw, frames


class _SafeUnpickler(pickle.Unpickler):
    _ALLOWED = {("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.core.multiarray", "_reconstruct"),
                ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"),
                ("numpy._core.multiarray", "scalar")}

    def find_class(self, module, name):
        if (module, name) in self._ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")
