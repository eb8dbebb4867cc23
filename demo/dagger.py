"""On-policy data, labelled by the expert (DAgger-style): the states a trained policy drives itself into.

A policy trained only on expert driving never sees the states its own mistakes lead to (facing a wall,
off the path, in a corner), and in closed loop it gets stuck there. This tool collects exactly those
states: for each rollout it samples a task (start, goal) like the benchmark does, lets the *policy*
drive for a random number of steps through the benchmark's own `EpisodeRunner` (same motion rule), then
hands over to the expert at that state and records the expert's drive from there to the goal, as an
ordinary trajectory. Several hand-over points per rollout cover early and late mistakes.

Two ways to pick the hand-over points (``handover_at``):

* ``"steps"``: at policy steps drawn uniformly from [min_steps, max_steps]. When the policy pins itself against a
  wall early, most of these land on the same frozen state (a blocked move changes neither pose nor frame).
* ``"collision"``: at each of the policy's first ``handovers`` blocked moves (up to max_steps). After the expert's
  drive is recorded, the policy goes on from the expert's pose ``resume_after`` frames into that drive (out of the
  wall's reach), so the next hand-over is a new state rather than a copy of the last one. With ``rewind`` R > 0
  the hand-over is from the pose k steps before the blocked move (k drawn from 0..R): the approach, where the
  wall was still in the camera's view (a robot pinned by a wall beside it sees an open view ahead).
* ``"near-goal"``: at the first step within ``near_radius`` of the goal (not yet within the benchmark's 0.5 m),
  then at later steps there that moved less than half a step (creeping or blocked) and are at least 0.2 m or 20
  degrees from the earlier hand-overs, at most ``handovers`` in all; the policy goes on from the same state.
  This is the final approach: a policy that takes a goal 1 m away for one it has reached creeps there until its
  steps run out.

With ``guard`` the policy drives through the demo's guard (:class:`pignav_demo.navstack.GuardedMotion`), as the
navigation stack does, so the states are the ones a guarded robot reaches (it gets near far more goals).

The output is a normal dataset in the GNM layout (see `pignav_demo.datagen`), readable by
``pignav train --data DIR``: trajectory ``r<scene:04d>_<rollout:05d>_h<k>`` starts where the policy was
after its k-th hand-over point. Deterministic for (seed, scene, rollout) and the policy's weights.
"""

from __future__ import annotations

import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pignav_sdk.config import MAX_CONTEXT_FRAMES

from . import journal
from .benchmark import LEVELS, SUCCESS_RADIUS, Episode, EpisodeRunner, load_policy, policy_camera
from .datagen import (
    DatagenConfig,
    DatagenError,
    Trajectory,
    _sample_task,
    _validate_camera,
    _validate_clearance,
    drive_expert,
    job_key,
    split_finished,
    start_journal,
    write_dataset_json,
    write_trajectory,
)
from .expert import Planner, path_length
from .robot import CameraConfig, World, resolve_camera, wrap_angle

GENERATOR_VERSION = "pignav_demo.dagger/1"
HANDOVER_AT = ("steps", "collision", "near-goal")


@dataclass
class DaggerConfig:
    """Options of :func:`generate_onpolicy`.

    Attributes:
        model: checkpoint (bundled name or directory) whose mistakes to collect.
        scenes: scene seeds; rollouts: rollouts *per scene*; out: output folder (new or empty).
        handovers: hand-over points per rollout, at policy steps drawn from [min_steps, max_steps].
        min_length_m, max_length_m: geodesic start-goal distance range of the tasks.
        max_frames: cap on the frames of each recorded expert drive; a short cap spends the data on the
            states the policy reached (and the expert's first moves out of them) rather than on long
            expert drives that look like ordinary expert data.
        handover_at: ``"steps"`` (random steps), ``"collision"`` (blocked moves) or ``"near-goal"`` (the final
            approach); see the module docstring.
        resume_after: with ``"collision"``, the frame of the expert's drive the policy resumes from.
        rewind: with ``"collision"``, hand over up to this many policy steps before the blocked move.
        near_radius: with ``"near-goal"``, hand over within this many metres of the goal.
        guard: drive the policy through the demo's guard (:class:`pignav_demo.navstack.GuardedMotion`).
        clearance_weight, preferred_clearance: the expert's clearance-keeping paths for the recorded drives
            (:class:`pignav_demo.expert.Planner`; weight 0: shortest paths). Tasks and the policy's episodes use
            the benchmark's planner either way.
        context_prefix: K > 0 writes, before each recorded drive, the K frames the robot saw before the
            hand-over (rendered again at its real past poses: the policy's steps, blocked ones included, and
            the expert's frames it resumed after), marked ``"context_prefix": K`` in the sidecar's row: context
            frames for a model with `PigNavConfig.context_frames`, never samples (`NavDataset` skips them). A
            drive that starts at the episode's start gets fewer (its row says how many).
        camera_hfov_deg, camera_forward_m, camera_height_m: the robot camera (None: the one `model` was
            trained with, as its checkpoint records it, else the standard robot camera's); ``dataset.json``
            records the camera rendered.
    """

    model: str
    scenes: list[int] = field(default_factory=lambda: [0])
    rollouts: int = 20
    out: str = "data/onpolicy"
    handovers: int = 2
    min_steps: int = 3
    max_steps: int = 60
    min_length_m: float = 2.0
    max_length_m: float = 16.0
    max_frames: int = 160
    image_size: int = 96
    seed: int = 0
    spacing: float = 0.25
    workers: int = 1
    write_npy: bool = True
    handover_at: str = "steps"
    resume_after: int = 3
    rewind: int = 0
    near_radius: float = 1.5
    guard: bool = False
    clearance_weight: float = 0.0
    preferred_clearance: float = 0.3
    context_prefix: int = 0
    camera_hfov_deg: float | None = None
    camera_forward_m: float | None = None
    camera_height_m: float | None = None

    @property
    def camera(self) -> CameraConfig:
        """The camera given by the ``camera_*`` fields, the standard robot camera's values where None
        (`generate_onpolicy` fills them from the model's recorded camera first)."""
        return resolve_camera(None, self.image_size, hfov_deg=self.camera_hfov_deg, forward_m=self.camera_forward_m,
                              height_m=self.camera_height_m)[0]

    def validate(self) -> None:
        if not self.scenes or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in self.scenes):
            raise DatagenError(f"scenes must be non-negative integers, got {self.scenes!r}")
        if self.rollouts < 1 or self.handovers < 1 or self.workers < 1:
            raise DatagenError("rollouts, handovers and workers must be >= 1")
        if isinstance(self.max_frames, bool) or not isinstance(self.max_frames, int) or self.max_frames < 2:
            raise DatagenError(f"max_frames must be an integer >= 2, got {self.max_frames!r}")
        if not 0 < self.min_length_m < self.max_length_m:
            raise DatagenError(f"need 0 < min_length_m < max_length_m, got {self.min_length_m}, {self.max_length_m}")
        if not 0 <= self.min_steps <= self.max_steps:
            raise DatagenError(f"need 0 <= min_steps <= max_steps, got {self.min_steps}, {self.max_steps}")
        if self.handover_at not in HANDOVER_AT:
            raise DatagenError(f"handover_at must be one of {', '.join(HANDOVER_AT)}, got {self.handover_at!r}")
        if isinstance(self.resume_after, bool) or not isinstance(self.resume_after, int) or self.resume_after < 1:
            raise DatagenError(f"resume_after must be an integer >= 1, got {self.resume_after!r}")
        if isinstance(self.rewind, bool) or not isinstance(self.rewind, int) or self.rewind < 0:
            raise DatagenError(f"rewind must be an integer >= 0, got {self.rewind!r}")
        if not isinstance(self.near_radius, (int, float)) or not SUCCESS_RADIUS < self.near_radius <= 10:
            raise DatagenError(f"near_radius must be in ({SUCCESS_RADIUS}, 10] metres (beyond the benchmark's "
                               f"success radius), got {self.near_radius!r}")
        _validate_clearance(self.clearance_weight, self.preferred_clearance)
        _validate_camera(self)
        if isinstance(self.context_prefix, bool) or not isinstance(self.context_prefix, int) or not (
            0 <= self.context_prefix <= MAX_CONTEXT_FRAMES
        ):
            raise DatagenError(
                f"context_prefix must be an integer in 0..{MAX_CONTEXT_FRAMES}, got {self.context_prefix!r}"
            )


_STATE: dict = {}


def _setup(cfg: DaggerConfig, scene: int):
    key = (scene, cfg.camera, cfg.model, cfg.clearance_weight, cfg.preferred_clearance)
    if _STATE.get("key") != key:
        if "world" in _STATE:
            _STATE["world"].close()
        import torch

        torch.set_num_threads(1)  # one process per core
        world = World(scene, camera=cfg.camera)
        _STATE.update(key=key, world=world, planner=Planner(world.grid), policy=load_policy(cfg.model),
                      expert=Planner(world.grid, clearance_weight=cfg.clearance_weight,
                                     preferred_clearance=cfg.preferred_clearance))
    return _STATE["world"], _STATE["planner"], _STATE["policy"]


def rollout(cfg: DaggerConfig, scene: int, index: int) -> list[tuple[Trajectory, int]]:
    """One rollout: policy driving, with expert drives recorded from `cfg.handovers` of its states; each with
    the number of context frames before it (`DaggerConfig.context_prefix`)."""
    world, planner, policy = _setup(cfg, scene)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, scene, index, 7]))
    start, goal = _sample_task(planner, rng, cfg.min_length_m, cfg.max_length_m)
    path = planner.shortest_path(start, goal)
    h0 = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0]) if len(path) > 1 else 0.0
    h1 = math.atan2(path[-1, 1] - path[-2, 1], path[-1, 0] - path[-2, 0]) if len(path) > 1 else 0.0
    start_pose = (float(start[0]), float(start[1]), float(wrap_angle(h0 + rng.uniform(-1.5, 1.5))))
    goal_pose = (float(goal[0]), float(goal[1]), float(h1))
    d = path_length(path)
    level = next((lv for lv, (lo, hi) in LEVELS.items() if lo <= d < hi), "hard")
    episode = Episode(scene, level, index, start_pose, goal_pose, d, path)
    motion = None
    if cfg.guard:
        from .navstack import GuardedMotion

        motion = GuardedMotion()
    runner = EpisodeRunner(world, policy, planner=planner, max_steps=cfg.max_steps + 1, motion=motion)
    runner.reset(episode)
    dg = DatagenConfig(scenes=[scene], image_size=cfg.image_size, spacing=cfg.spacing, max_frames=cfg.max_frames)
    out = []

    def hand_over(k: int, back: int = 0):
        """Record the expert's drive from the current pose (`back` steps before the policy's last one);
        returns its poses (T, 3) and frames."""
        pose = world.pose
        prefix = past_poses(cfg.context_prefix, back)
        pre_frames = []
        for p in prefix:  # the frames the robot saw before this pose, rendered again where it was
            world.set_pose(p, check=False)
            pre_frames.append(world.render())
        world.set_pose(pose, check=False)
        positions, yaws, frames, _ = drive_expert(world, _STATE["expert"], dg, rng, goal)
        world.set_pose(pose, check=False)  # back to where the policy was
        if len(positions) >= 2:
            traj = Trajectory(f"r{scene:04d}_{index:05d}_h{k}", scene, positions, yaws, frames, goal, True, False)
            if prefix:
                pre = np.asarray(prefix, np.float64)
                traj.positions = np.concatenate([pre[:, :2], positions])
                traj.yaws = np.concatenate([pre[:, 2], yaws])
                traj.frames = np.concatenate([np.stack(pre_frames), frames])
            out.append((traj, len(prefix)))
        return np.concatenate([positions, yaws[:, None]], 1), frames

    #: every pose the robot has been at, in order (policy steps, blocked ones too, and expert frames it resumed after)
    track: list[tuple[float, float, float]] = [tuple(world.pose)]

    def past_poses(n: int, back: int = 0) -> list[tuple[float, float, float]]:
        """The `n` poses before ``track[-1 - back]``, oldest first (fewer at the episode's start)."""
        end = len(track) - 1 - back
        return track[max(0, end - n) : end] if n else []

    def policy_step() -> dict:
        info = runner.step()
        track.append(tuple(world.pose))
        return info

    def sync_history() -> None:
        """After a jump (rewind, resume into the expert's drive): give a policy with context frames the frames
        the robot saw at its last poses before this one, as if it had driven them itself."""
        K = int(getattr(policy, "context_frames", 0) or 0)
        if not K:
            return
        pose = world.pose
        policy.reset()  # forgets the frames of the moves undone or driven by the expert
        for p in past_poses(K):
            world.set_pose(p, check=False)
            policy.observe(world.render())
        world.set_pose(pose, check=False)

    if cfg.handover_at == "steps":
        stops = sorted(int(s) for s in rng.integers(cfg.min_steps, cfg.max_steps + 1, size=cfg.handovers))
        for k, stop in enumerate(stops):
            while runner.steps < stop and not runner.done:
                policy_step()
            if runner.done and runner.success:
                break  # the policy got there by itself: nothing to correct
            hand_over(k)  # and let the policy go on from the same state
        return out
    if cfg.handover_at == "near-goal":
        taken: list[tuple[float, float, float]] = []
        while len(taken) < cfg.handovers and not runner.done:
            moved = policy_step()["moved"]
            x, y, yaw = world.pose
            if runner.done or runner.steps < cfg.min_steps or math.hypot(x - goal[0], y - goal[1]) > cfg.near_radius:
                continue
            if taken and moved >= 0.5 * runner.step_m:
                continue  # still closing in at full speed: the first hand-over already labels this approach
            if any(math.hypot(x - a, y - b) < 0.2 and abs(wrap_angle(yaw - c)) < math.radians(20)
                   for a, b, c in taken):
                continue  # the same state again (a creeping robot): nothing new to label
            hand_over(len(taken))
            taken.append((x, y, yaw))
        return out
    k = 0
    while k < cfg.handovers and not runner.done:
        info = policy_step()
        if not info["collided"] or info["success"] or runner.steps < cfg.min_steps:
            continue
        back = 0
        if cfg.rewind:  # the pose the robot really was at `back` moves ago (expert frames it resumed after count)
            back = min(int(rng.integers(0, cfg.rewind + 1)), len(track) - 1)
            world.set_pose(track[len(track) - 1 - back], check=False)
        poses, _ = hand_over(k, back)
        k += 1
        # go on from a few frames into the expert's drive: the next blocked move is a new state
        resume = min(cfg.resume_after, len(poses) - 1)
        del track[len(track) - back :]
        track.extend(tuple(float(v) for v in p) for p in poses[1 : resume + 1])
        world.set_pose(poses[resume], check=False)
        sync_history()
    return out


def _job(args: tuple[dict, int, int]) -> list[dict]:
    cfg_d, scene, index = args
    cfg = DaggerConfig(**cfg_d)
    rows = []
    for traj, prefix in rollout(cfg, scene, index):
        write_trajectory(traj, Path(cfg.out), write_npy=cfg.write_npy)
        rows.append({"name": traj.name, "scene": scene, "rollout": index, "frames": len(traj.positions),
                     "length_m": round(path_length(traj.positions[prefix:]), 4),
                     **({"context_prefix": prefix} if cfg.context_prefix else {})})
    journal.record(cfg.out, job_key(scene, index), rows)
    return rows


def generate_onpolicy(cfg: DaggerConfig, *, progress: bool = True, resume: bool = False) -> dict:
    """Run all rollouts and write the dataset; returns the sidecar written to ``OUT/dataset.json``.

    ``resume``: finish an interrupted run into ``cfg.out`` with the same options and the same weights (as
    `pignav_demo.datagen.generate_dataset`; the journal records the checkpoint's sha256, so a model retrained
    under the same name is refused).
    """
    cfg.validate()
    out = Path(cfg.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not resume:
        raise DatagenError(f"output folder {out} exists and is not empty; choose a new --out"
                           + (", or --resume to finish an interrupted run into it"
                              if (out / journal.PROGRESS).is_dir() else ""))
    policy = load_policy(cfg.model)  # fail early, in this process, with the loader's clear message
    camera, warnings = policy_camera(policy, cfg.image_size, hfov_deg=cfg.camera_hfov_deg,
                                     forward_m=cfg.camera_forward_m, height_m=cfg.camera_height_m)  # fmt: skip
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    cfg = replace(cfg, camera_hfov_deg=camera.hfov_deg, camera_forward_m=camera.forward_m,
                  camera_height_m=camera.height_m)  # what the workers render: the model's camera unless overridden
    sha = (getattr(policy, "provenance", None) or {}).get("sha256")  # None for a random policy
    done = start_journal(cfg, resume=resume, pattern=r"r\d{4,}_\d{5,}_h\d+",
                         generator=GENERATOR_VERSION, extra={"weights_sha256": sha})
    if done is None:
        return json.loads((out / "dataset.json").read_text())
    jobs = [(asdict(cfg), s, k) for s in cfg.scenes for k in range(cfg.rollouts)]
    rows, jobs = split_finished(jobs, done)
    with tqdm(total=len(jobs) + len(done), initial=len(done), desc="on-policy rollouts", unit="rollout",
              disable=not progress) as bar:
        if cfg.workers == 1:
            for j in jobs:
                rows += _job(j)
                bar.update(1)
        else:
            with ProcessPoolExecutor(max_workers=cfg.workers) as pool:
                for r in pool.map(_job, jobs, chunksize=max(1, min(8, len(jobs) // (4 * cfg.workers)))):
                    rows += r
                    bar.update(1)
    rows.sort(key=lambda r: r["name"])
    meta = write_dataset_json(out, cfg, rows, GENERATOR_VERSION, model=cfg.model, weights_sha256=sha)
    journal.finish(out)
    return meta
