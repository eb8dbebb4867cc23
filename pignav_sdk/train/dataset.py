"""Navigation datasets in the GNM / visualnav-transformer layout, and the paper's training samples.

A dataset folder holds one folder per trajectory::

    DIR/<traj>/0.jpg, 1.jpg, ...      camera frames (any size; RGB after decoding)
    DIR/<traj>/traj_data.pkl          {"position": (T, 2) metres, "yaw": (T,) radians}, world frame

plus the dataset's `metric_waypoint_spacing` (metres between frames), read from a JSON sidecar in
DIR (`dataset.json` or any `*.json` with that key) or given explicitly. ``traj_data.pkl`` is read with
a restricted unpickler that only rebuilds plain containers and numpy arrays.

A sample (the paper's): observation at frame t, goal at frame g >= t, and targets relative to the
robot at t, all in units of the dataset's spacing:

* ``waypoints`` (N, 4): poses at t+1 .. t+N, padded with the last pose past the goal g
  (so the policy learns to stop at the goal) and past the trajectory's end;
* ``relative_pose`` (4,): the pose at g;
* ``distance`` (): path length from t to g, the sum of step lengths (not of squared steps: the paper's
  formula has a typo);
* ``global_path`` (N, 4): poses at t + floor(k (g - t) / N), k = 1 .. N;
* ``negative`` (): 0 for these samples. With ``negative_prob`` > 0, that share of the samples takes its goal
  from *another place of the same building* instead (a look-alike: same textures, same furniture), at least
  ``negative_min_distance`` metres away in a straight line. Its only target is the distance head's, and only a
  lower bound: the straight-line distance (a path is never shorter), capped at ``negative_max_distance``
  (default: the farthest goal a plain sample shows, ``max_goal_frames`` spacings); the loss penalises predictions
  below it (see `pignav_sdk.train.losses`). ``negative`` is 1 and the pose targets
  are zeros (the losses skip them). Negatives need to know which trajectories share one metric frame: a
  ``dataset.json`` whose ``"frame"`` starts with ``"world"`` and whose ``"trajectories"`` rows give each one's
  ``"scene"`` says that trajectories of the same scene do (across folders too). The simulator's datasets say
  so; public ones (each trajectory in its own odometry frame) get no negatives.
* ``backward`` (): only with ``backward_prob`` > 0, that share of the plain samples (with g > t) swapped: the
  observation is frame g and the goal frame t, *behind* the robot, as a topological map and the navigator also read
  pairs (both ways, `pignav_sdk.topomap`) while training never shows them. Its only target is the distance, the same
  path length; ``backward`` is 1 and the pose targets are zeros (the losses skip them).
* ``cross`` (): only with ``cross_prob`` > 0, that share of the plain samples takes its goal from *another drive's*
  frame near the observation, from a ``pairs.json`` beside ``dataset.json`` that gives such pairs with the path
  length between them (`read_pairs`; `pignav-demo pairs` writes one from the simulator's planner). A map asks which
  of its nearby places the robot is at, across the passes that made it, while the other samples show near pairs only
  along one drive. Its only target is that distance, exactly; ``cross`` is 1 and the pose targets are zeros (the
  losses skip them). A pair is read both ways (either frame the observation).

With ``context_frames`` = K > 0 (a model with `PigNavConfig.context_frames`), a sample also holds the frames at
t-1 .. t-K; those before the segment's first frame are black, "no such frame" (as `Policy.step` pads an
episode's first steps). A
trajectory whose ``dataset.json`` row says ``"context_prefix": P`` starts with P frames that are context only
(what the robot saw before a recorded drive began, e.g. `pignav-demo onpolicy --context-prefix`): they are
never observations of a sample, whatever ``context_frames`` is. ``"sample_frames": n`` in a row makes only the
first n frames after the prefix observations (the rest are still waypoint, goal and path targets): a folder of
symlinks to another's trajectories with such rows weights the states a drive starts from. ``"blocked_tries":
n`` shows the row's samples as after n more blocked tries at the same pose: the newest n context frames are the
observation itself, then the recorded frames (for drives handed over where the robot was blocked, `pignav-demo
onpolicy --handover-at collision`: a robot that keeps trying sees exactly that). ``"goal": "end"`` in a row makes
every sample's goal the segment's last frame instead of one up to ``max_goal_frames`` ahead (with ``"sample_frames"``,
pairs a fixed distance apart: e.g. a turn in place's first frames against its last). Crops,
colour jitter and mirroring are drawn once per sample and applied to the observation and its context alike,
so a robot that has not moved shows the model identical frames in training as in a rollout (black frames stay
black).

Trajectories are split where one step is more than 5x the trajectory's mean step (the paper's cleaning; the mean
of the steps that move, so frames of standing still do not make ordinary steps look like jumps).
Frames (from ``<traj>/frames.npy`` when present, else the JPEGs) are decoded once into a uint8 cache
(``<DIR>/.pignav_cache/``) at the model's input size, so training reads arrays instead of decoding JPEGs.
"""

from __future__ import annotations

import io
import json
import pickle
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from ..config import MAX_CONTEXT_FRAMES, PreprocessConfig
from ..errors import InvalidInputError
from ..preprocess import _crop_resize as crop_resize
from ..preprocess import preprocess_images
from ..units import metric_to_pose4, relative_poses

JUMP_FACTOR = 5.0
MOVING_STEP_M = 1e-3  # split_at_jumps' default: steps shorter than this (m) are standing still, out of the mean
MOVING_SHARE = 0.1  # load_trajectories: steps shorter than this share of the spacing are standing still
CACHE_VERSION = 2


class _SafeUnpickler(pickle.Unpickler):
    """Rebuilds dicts, lists, numbers and numpy arrays only; anything else is refused."""

    ALLOWED = {
        ("numpy", "ndarray"),
        ("numpy", "dtype"),
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy._core.multiarray", "scalar"),
        ("collections", "OrderedDict"),
    }

    def find_class(self, module: str, name: str):
        if (module, name) in self.ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to load {module}.{name} from traj_data.pkl")


def read_traj_data(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a GNM ``traj_data.pkl`` -> (positions (T, 2) float64 metres, yaws (T,) float64 radians)."""
    path = Path(path)
    try:
        data = _SafeUnpickler(io.BytesIO(path.read_bytes())).load()
    except (pickle.UnpicklingError, EOFError, ValueError) as exc:
        raise InvalidInputError(f"{path}: not a plain traj_data.pkl ({exc})") from None
    if not isinstance(data, dict) or "position" not in data or "yaw" not in data:
        raise InvalidInputError(f"{path}: expected a dict with 'position' (T, 2) and 'yaw' (T,)")
    pos = np.asarray(data["position"], dtype=np.float64)
    yaw = np.asarray(data["yaw"], dtype=np.float64).reshape(-1)
    if pos.ndim != 2 or pos.shape[1] < 2 or len(pos) != len(yaw):
        raise InvalidInputError(f"{path}: position {pos.shape} and yaw {yaw.shape} do not match (T, 2) / (T,)")
    return pos[:, :2], yaw


@dataclass
class Trajectory:
    """One clean segment of a recorded trajectory (world frame, metres / radians)."""

    name: str
    positions: np.ndarray  # (T, 2)
    yaws: np.ndarray  # (T,)
    frames: list[Path]  # T image files
    spacing: float  # metres per normalised unit
    array: Path | None = None  # <traj>/frames.npy: the same frames as uint8 (T_full, H, W, 3), if present
    start: int = 0  # index of this segment's first frame in the full trajectory
    first_sample: int = 0  # frames before this one are context only (the sidecar's "context_prefix")
    end_sample: int | None = None  # observations end before this frame (the sidecar's "sample_frames"); None: all
    blocked_tries: int = 0  # seen as after this many more blocked moves (the sidecar's "blocked_tries")
    goal_at_end: bool = False  # every goal is the last frame (the sidecar's "goal": "end")

    def __len__(self) -> int:
        return len(self.positions)


def split_at_jumps(
    positions: np.ndarray, factor: float = JUMP_FACTOR, min_step: float = MOVING_STEP_M
) -> list[tuple[int, int]]:
    """[start, end) index ranges of a trajectory with every step > factor x mean step removed. The mean is over the
    steps that move (longer than `min_step` metres; `load_trajectories` gives a tenth of the dataset's spacing):
    frames where the robot stands still or jitters in place (at the start of a drive, blocked against a wall) would
    otherwise lower it until ordinary driving steps counted as jumps and whole drives were dropped. As in the paper's
    rule, a jump in a drive of very few moving steps raises the mean itself and may go uncut."""
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    moving = steps[steps > min_step]
    if len(moving) == 0:
        return [(0, len(positions))]
    cuts = np.flatnonzero(steps > factor * moving.mean()) + 1
    bounds = [0, *cuts.tolist(), len(positions)]
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b - a >= 2]


def dataset_spacing(root: Path) -> float | None:
    """The `metric_waypoint_spacing` from a JSON sidecar in `root`, if there is one."""
    candidates = [root / "dataset.json", *sorted(root.glob("*.json"))]
    for path in candidates:
        if path.is_file():
            try:
                meta = json.loads(path.read_text())
            except json.JSONDecodeError:
                continue
            if isinstance(meta, dict) and "metric_waypoint_spacing" in meta:
                return float(meta["metric_waypoint_spacing"])
    return None


def data_camera(roots: Sequence[str | Path]) -> tuple[dict | None, list[dict]]:
    """The recording camera the data folders' ``dataset.json`` sidecars declare (their ``"camera"`` object, as
    `pignav-demo datagen` / ``onpolicy`` write it, without its ``image_size``: frames are resized anyway).
    Returns ``(camera, cameras)``: the camera when every folder that declares one declares the same (None when
    none does, or they differ), and the distinct ones found. Folders without a sidecar camera (public datasets,
    older generators) are skipped."""
    found: list[dict] = []
    for root in roots:
        path = parse_root(root)[0] / "dataset.json"
        try:
            meta = json.loads(path.read_text()) if path.is_file() else {}
        except json.JSONDecodeError:
            continue
        camera = meta.get("camera") if isinstance(meta, dict) else None
        if isinstance(camera, dict):
            camera = {k: v for k, v in camera.items() if k != "image_size"}
            if camera not in found:
                found.append(camera)
    return (found[0] if len(found) == 1 else None), found


def frame_groups(root: Path) -> dict[str, str]:
    """{trajectory folder name: frame group} for the trajectories of `root` that share a metric frame with others
    of the same group (see the module docstring); empty when the sidecar does not say so."""
    path = root / "dataset.json"
    try:
        meta = json.loads(path.read_text()) if path.is_file() else {}
    except json.JSONDecodeError:
        return {}
    if not isinstance(meta, dict) or not str(meta.get("frame", "")).startswith("world"):
        return {}
    rows = meta.get("trajectories", [])
    return {str(r["name"]): f"world:{r['scene']}" for r in rows if isinstance(r, dict) and "name" in r and "scene" in r}


PAIRS_FILE = "pairs.json"


def read_pairs(root: str | Path) -> list[tuple[str, int, str, int, float]] | None:
    """The cross-drive frame pairs of a dataset folder's ``pairs.json``, or None when it has none.

    The file (as `pignav-demo pairs` writes it) holds ``"trajectories"``, a list of trajectory folder names, and
    ``"pairs"``, rows ``[a, i, b, j, metres]``: frame i of trajectory ``trajectories[a]`` and frame j of
    ``trajectories[b]`` (indices into their ``traj_data.pkl``) are ``metres`` apart along the shortest path the
    robot can drive (at least their straight-line distance). Returns rows ``(name_a, i, name_b, j, metres)``.
    """
    path = Path(root) / PAIRS_FILE
    if not path.is_file():
        return None
    try:
        meta = json.loads(path.read_text())
        names = [str(n) for n in meta["trajectories"]]
        rows = [(names[int(a)], int(i), names[int(b)], int(j), float(d)) for a, i, b, j, d in meta["pairs"]]
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, IndexError) as exc:
        raise InvalidInputError(f"{path}: not a pairs file ({type(exc).__name__}: {exc}); expected "
                                "{'trajectories': [names], 'pairs': [[a, i, b, j, metres], ...]}, as "
                                "`pignav-demo pairs` writes it") from None  # fmt: skip
    bad = [r for r in rows if not (r[1] >= 0 and r[3] >= 0 and np.isfinite(r[4]) and r[4] >= 0)]
    if bad:
        raise InvalidInputError(f"{path}: {len(bad)} pairs have a negative frame index or a distance that is not a "
                                f"finite number of metres >= 0, e.g. {list(bad[0])}")  # fmt: skip
    return rows


def sample_ranges(root: Path) -> dict[str, tuple[int, int | None, int, bool]]:
    """{trajectory folder name: (leading context-only frames, observation frames after them or None, blocked
    tries, goal always the last frame)} from the sidecar's rows' ``context_prefix``, ``sample_frames``,
    ``blocked_tries`` and ``goal`` (module docstring)."""
    path = root / "dataset.json"
    try:
        meta = json.loads(path.read_text()) if path.is_file() else {}
    except json.JSONDecodeError:
        return {}
    rows = meta.get("trajectories", []) if isinstance(meta, dict) else []
    out = {}
    for r in rows:
        if not isinstance(r, dict) or "name" not in r:
            continue
        prefix, n, tries = r.get("context_prefix", 0), r.get("sample_frames"), r.get("blocked_tries", 0)
        for key, v, low in (("context_prefix", prefix, 0), ("sample_frames", n if n is not None else 1, 1),
                            ("blocked_tries", tries, 0)):  # fmt: skip
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise InvalidInputError(f"{path}: trajectory {r['name']!r} has {key} {v!r}; expected an integer "
                                        f">= {low}")  # fmt: skip
        goal = r.get("goal", "any")
        if goal not in ("any", "end"):
            raise InvalidInputError(f"{path}: trajectory {r['name']!r} has goal {goal!r}; expected 'end' (the goal "
                                    "is always the last frame) or 'any' (the default: up to max_goal_frames ahead)")
        if prefix or n is not None or tries or goal == "end":
            out[str(r["name"])] = (prefix, n, tries, goal == "end")
    return out


def load_trajectories(root: str | Path, spacing: float | None = None) -> list[Trajectory]:
    """All trajectory segments of one GNM-layout dataset folder, sorted by name."""
    root = Path(root)
    if not root.is_dir():
        raise InvalidInputError(f"dataset folder {root} does not exist")
    spacing = spacing if spacing is not None else dataset_spacing(root)
    if spacing is None or spacing <= 0:
        raise InvalidInputError(
            f"{root}: no metric_waypoint_spacing; add a dataset.json with it or pass it as DIR:SPACING "
            "(e.g. RECON 0.25, SCAND 0.38, GoStanford 0.12 in visualnav-transformer's data_config.yaml)"
        )
    out = []
    ranges = sample_ranges(root)
    for pkl in sorted(root.glob("*/traj_data.pkl")):
        folder = pkl.parent
        pos, yaw = read_traj_data(pkl)
        frames = [folder / f"{i}.jpg" for i in range(len(pos))]
        missing = [f.name for f in frames if not f.is_file()]
        if missing:
            raise InvalidInputError(
                f"{folder}: traj_data.pkl has {len(pos)} poses but frames {missing[:3]} are missing"
            )
        array = folder / "frames.npy"
        array = array if array.is_file() else None
        prefix, n, tries, goal_end = ranges.get(folder.name, (0, None, 0, False))
        end = len(pos) if n is None else min(len(pos), prefix + n)  # observations: frames prefix .. end - 1
        for k, (a, b) in enumerate(split_at_jumps(pos, min_step=MOVING_SHARE * spacing)):
            if b <= prefix or a >= end:
                continue  # no observation in this segment: no sample to draw
            out.append(Trajectory(f"{folder.name}#{k}", pos[a:b], yaw[a:b], frames[a:b], spacing, array, a,
                                  max(0, prefix - a), None if end >= b else end - a, tries, goal_end))  # fmt: skip
    if not out:
        raise InvalidInputError(f"{root}: no <traj>/traj_data.pkl found; is this a GNM-layout dataset?")
    return out


def sample_targets(traj: Trajectory, t: int, g: int, num_waypoints: int = 10) -> dict[str, np.ndarray]:
    """The paper's targets for observation frame t and goal frame g of `traj`, normalised by its spacing."""
    T, N = len(traj), num_waypoints
    if not 0 <= t <= g < T:
        raise IndexError(f"need 0 <= t <= g < {T}, got t={t}, g={g}")
    wp_idx = np.minimum(np.arange(t + 1, t + N + 1), g)  # padded past the goal (and so the end)
    gp_idx = t + (np.arange(1, N + 1) * (g - t)) // N
    idx = np.concatenate([[t], wp_idx, [g], gp_idx])
    rel = relative_poses(traj.positions[idx], traj.yaws[idx], origin=0)  # metres, frame at t
    steps = np.linalg.norm(np.diff(traj.positions[t : g + 1], axis=0), axis=1)
    s = traj.spacing
    return {
        "waypoints": metric_to_pose4(rel[1 : N + 1], s),
        "relative_pose": metric_to_pose4(rel[N + 1], s),
        "distance": np.float32(steps.sum() / s),
        "global_path": metric_to_pose4(rel[N + 2 :], s),
    }


def _cache_key(trajectories: list[Trajectory], image_size: int, crop: str) -> str:
    """A name for the decoded frames of `trajectories`: their paths, and the size and modification time of every
    file read, so a dataset rendered again into the same folder is decoded again instead of read stale."""
    h = zlib.crc32(f"v{CACHE_VERSION}:{image_size}:{crop}".encode())  # frames.npy or JPEGs: same pixels
    for traj in trajectories:
        files = [*traj.frames, traj.array] if traj.array is not None else traj.frames
        for f in files:
            st = f.stat()
            h = zlib.crc32(f"{f}:{st.st_size}:{st.st_mtime_ns}".encode(), h)
    return f"{h:08x}"


def decode_frames(
    trajectories: list[Trajectory], image_size: int, crop: str, cache_dir: Path | None, progress: bool = True
) -> np.ndarray:
    """Decode, crop and resize every frame once: -> (M, S, S, 3) uint8 RGB (memory-mapped when cached).

    A trajectory's ``frames.npy`` (raw uint8 frames, as datagen writes them) is used instead of its JPEGs
    when present: it is what a live camera gives, without JPEG artefacts.
    """
    frames = [f for t in trajectories for f in t.frames]
    if cache_dir is not None:
        cache_dir.mkdir(parents=True, exist_ok=True)
        path = cache_dir / f"frames_{image_size}_{crop}_{_cache_key(trajectories, image_size, crop)}.npy"
        if path.is_file():
            arr = np.load(path, mmap_mode="r")
            if arr.shape == (len(frames), image_size, image_size, 3):
                return arr
    out = np.empty((len(frames), image_size, image_size, 3), dtype=np.uint8)
    from tqdm.auto import tqdm

    i = 0
    for traj in tqdm(trajectories, desc=f"decoding frames to {image_size}px", disable=not progress, unit="traj"):
        raw = np.load(traj.array, mmap_mode="r") if traj.array is not None else None
        if raw is not None and (raw.ndim != 4 or raw.shape[-1] != 3 or len(raw) < traj.start + len(traj)):
            raw = None  # not the frames we expect: fall back to the JPEGs
        for k, f in enumerate(traj.frames):
            if raw is not None:
                img = np.asarray(raw[traj.start + k])
            else:
                bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
                if bgr is None:
                    raise InvalidInputError(f"{f}: cannot be decoded as an image")
                img = bgr[:, :, ::-1]
            out[i] = crop_resize(img, image_size, crop)
            i += 1
    if cache_dir is not None:
        tmp = path.with_suffix(".tmp.npy")
        np.save(tmp, out)
        tmp.replace(path)
    return out


@dataclass
class Batch:
    """A training batch: preprocessed images (B, 3, S, S), normalised targets, and (for a model with context
    frames) the context (B, K, 3, S, S), frames t-1 .. t-K."""

    obs: torch.Tensor
    goal: torch.Tensor
    targets: dict[str, torch.Tensor]
    context: torch.Tensor | None = None
    spacing: torch.Tensor | None = None  # (B,) metres per normalised unit of each sample's dataset

    def to(self, device: torch.device) -> Batch:
        context = None if self.context is None else self.context.to(device)
        spacing = None if self.spacing is None else self.spacing.to(device)
        return Batch(self.obs.to(device), self.goal.to(device), {k: v.to(device) for k, v in self.targets.items()},
                     context, spacing)  # fmt: skip


class NavDataset:
    """Samples (obs at t, goal at g) from one or more GNM-layout datasets.

    Args:
        roots: dataset folders; each may be ``"DIR"`` or ``"DIR:SPACING"``.
        image_size: model input size; frames are cached at this size.
        preprocess: the checkpoint's preprocessing (shared with inference).
        max_goal_frames: goals are drawn uniformly from t .. t + max_goal_frames (clipped at the end).
        split: ``"train"``, ``"val"`` or ``"all"``; trajectories are assigned by a hash of their name.
        val_fraction: share of trajectories held out for validation.
        negative_prob: share of samples whose goal is a look-alike place of the same building (module docstring).
        negative_min_distance: metres (straight line) a negative goal is at least from the observation.
        negative_max_distance: metres at which a negative's lower bound is capped (None: ``max_goal_frames``
            spacings).
        backward_prob: share of the other samples read backward: observation and goal swapped, the distance the
            only target (module docstring).
        context_frames: K past frames per sample (frames t-1 .. t-K; module docstring); 0: none.
        cross_prob: share of the other samples whose goal is another drive's frame near the observation, the path
            distance between them the only target (from the folders' ``pairs.json``; module docstring).
    """

    def __init__(
        self,
        roots: list[str | Path],
        *,
        image_size: int,
        preprocess: PreprocessConfig | None = None,
        num_waypoints: int = 10,
        max_goal_frames: int = 40,
        split: str = "train",
        val_fraction: float = 0.05,
        cache: bool = True,
        progress: bool = True,
        negative_prob: float = 0.0,
        negative_min_distance: float = 3.0,
        negative_max_distance: float | None = None,
        context_frames: int = 0,
        backward_prob: float = 0.0,
        cross_prob: float = 0.0,
    ) -> None:
        if (isinstance(context_frames, bool) or not isinstance(context_frames, int)
                or not 0 <= context_frames <= MAX_CONTEXT_FRAMES):  # fmt: skip
            raise InvalidInputError(
                f"context_frames must be an integer in 0..{MAX_CONTEXT_FRAMES}, got {context_frames!r}"
            )
        self.context_frames = context_frames
        if split not in ("train", "val", "all"):
            raise InvalidInputError(f"split must be 'train', 'val' or 'all', got {split!r}")
        if not 0 <= negative_prob <= 1 or not negative_min_distance > 0:
            raise InvalidInputError(
                f"need 0 <= negative_prob <= 1 and negative_min_distance > 0 metres, got {negative_prob}, "
                f"{negative_min_distance}"
            )
        self.negative_prob = negative_prob
        if not 0 <= backward_prob <= 1:
            raise InvalidInputError(f"backward_prob must be in [0, 1], got {backward_prob}")
        self.backward_prob = backward_prob
        if not 0 <= cross_prob <= 1:
            raise InvalidInputError(f"cross_prob must be in [0, 1], got {cross_prob}")
        self.cross_prob = cross_prob
        if negative_max_distance is not None and not negative_max_distance > 0:
            raise InvalidInputError(f"negative_max_distance must be > 0 metres, got {negative_max_distance}")
        self.negative_min_distance = negative_min_distance
        self.negative_max_distance = negative_max_distance
        self.image_size = image_size
        self.preprocess = preprocess or PreprocessConfig()
        self.num_waypoints = num_waypoints
        self.max_goal_frames = max_goal_frames
        self.trajectories: list[Trajectory] = []
        groups: list[str | None] = []
        per_root = []
        for root in roots:
            path, spacing = parse_root(root)
            trajs = [t for t in load_trajectories(path, spacing) if _in_split(t.name, split, val_fraction)]
            named = frame_groups(path)
            groups += [named.get(t.name.split("#")[0]) for t in trajs]
            self.trajectories.extend(trajs)
            per_root.append((path, trajs))
        if not self.trajectories:
            raise InvalidInputError(f"no trajectories in the {split!r} split of {list(map(str, roots))}")
        arrays = [
            decode_frames(trajs, image_size, self.preprocess.crop, path / ".pignav_cache" if cache else None, progress)
            for path, trajs in per_root
            if trajs
        ]
        self.frames = arrays[0] if len(arrays) == 1 else np.concatenate(arrays)
        lengths = np.array([len(t) for t in self.trajectories])
        self.offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        # one sample per observation frame: (trajectory index, t); a context prefix holds no observations
        ranges = [(t.first_sample, n if t.end_sample is None else t.end_sample)
                  for n, t in zip(lengths, self.trajectories, strict=True)]  # fmt: skip
        self.index = np.concatenate(
            [np.stack([np.full(b - a, i), np.arange(a, b)], 1) for i, (a, b) in enumerate(ranges)]
        )
        # for negatives: every frame's position, and the frames of each shared metric frame
        self.positions = np.concatenate([t.positions for t in self.trajectories]).astype(np.float64)
        self.groups = groups
        self.group_frames: dict[str, np.ndarray] = {}
        for name in {g for g in groups if g is not None}:
            ids = [i for i, g in enumerate(groups) if g == name]
            self.group_frames[name] = np.concatenate([self.offsets[i] + np.arange(lengths[i]) for i in ids])
        if negative_prob > 0 and not self.group_frames:
            raise InvalidInputError(
                f"negative_prob {negative_prob} needs trajectories that share a metric frame, and none of "
                f"{list(map(str, roots))} says so (a dataset.json with a 'world' frame and each trajectory's "
                "'scene', as `pignav-demo datagen` writes); use negative_prob 0 for these datasets"
            )
        # for cross samples: each frame's partners in other drives (CSR over frames), metres along the path
        self.cross_start = self.cross_goal = self.cross_metres = None
        if cross_prob > 0:
            self._index_pairs(per_root, roots)

    def __len__(self) -> int:
        return len(self.index)

    def _index_pairs(self, per_root: list[tuple[Path, list[Trajectory]]], roots: list[str | Path]) -> None:
        """The folders' ``pairs.json`` rows as frame -> partner frames (both ways), for the frames loaded here."""
        src, dst, metres, found, base = [], [], [], False, 0
        for path, trajs in per_root:
            rows = read_pairs(path)
            segments: dict[str, list[tuple[int, int, int]]] = {}  # folder -> (start, length, global offset)
            for k, t in enumerate(trajs):
                segments.setdefault(t.name.split("#")[0], []).append((t.start, len(t), int(self.offsets[base + k])))
            base += len(trajs)
            if rows is None:
                continue
            found = True
            named = {n for r in rows for n in (r[0], r[2])}
            unknown = sorted(n for n in named if not (path / n / "traj_data.pkl").is_file())
            if unknown:
                raise InvalidInputError(
                    f"{path / PAIRS_FILE} names trajectories this folder does not have ({', '.join(unknown[:3])}"
                    f"{', ...' if len(unknown) > 3 else ''}): it was written for another dataset; write it again "
                    "with `pignav-demo pairs DIR`"
                )
            for a, i, b, j, d in rows:
                fa, fb = _frame_of(segments, a, i), _frame_of(segments, b, j)
                if fa >= 0 and fb >= 0:
                    src += [fa, fb]
                    dst += [fb, fa]
                    metres += [d, d]
        if not found:
            raise InvalidInputError(
                f"cross_prob {self.cross_prob} needs a {PAIRS_FILE} beside dataset.json, and none of "
                f"{list(map(str, roots))} has one: write it with `pignav-demo pairs DIR` (frames of other drives "
                "near each frame, with the path length between them), or use cross_prob 0"
            )
        src_a, dst_a, m_a = np.asarray(src, np.int64), np.asarray(dst, np.int64), np.asarray(metres, np.float64)
        straight = np.linalg.norm(self.positions[src_a] - self.positions[dst_a], axis=1) if len(src_a) else m_a
        wrong = np.flatnonzero(m_a < straight - 0.05)
        if len(wrong):  # a path is never shorter than the straight line: the file was made for other trajectories
            k = int(wrong[0])
            raise InvalidInputError(
                f"{len(wrong)} of the {PAIRS_FILE} pairs are closer along their path than in a straight line between "
                f"the trajectories' positions (e.g. {m_a[k]:.2f} m against {straight[k]:.2f} m): the file does not "
                "belong to these trajectories; write it again with `pignav-demo pairs DIR`"
            )
        order = np.argsort(src_a, kind="stable")
        self.cross_goal, self.cross_metres = dst_a[order], m_a[order]
        self.cross_start = np.searchsorted(src_a[order], np.arange(len(self.frames) + 1))

    def _pick_cross(self, frame: int, rng: np.random.Generator) -> tuple[int, float] | None:
        """(partner frame, metres along the path) for observation `frame`, or None (not drawn, or no partner)."""
        if self.cross_start is None or rng.uniform() >= self.cross_prob:
            return None
        a, b = self.cross_start[frame], self.cross_start[frame + 1]
        if a == b:
            return None
        k = int(rng.integers(a, b))
        return int(self.cross_goal[k]), float(self.cross_metres[k])

    def pick_goal(self, i: int, rng: np.random.Generator) -> tuple[int, int, int]:
        traj_id, t = (int(v) for v in self.index[i])
        traj = self.trajectories[traj_id]
        T = len(traj)
        g = T - 1 if traj.goal_at_end else int(rng.integers(t, min(t + self.max_goal_frames, T - 1) + 1))
        return traj_id, t, g

    def batch(
        self, indices: np.ndarray, rng: np.random.Generator, augment: bool = False, flip_prob: float = 0.0,
        max_crop: float = 0.1,
    ) -> Batch:
        """Assemble a batch for sample `indices`; goals (and augmentation) drawn from `rng`.

        With `flip_prob` > 0, that share of the samples is mirrored left-right: both images flipped and every
        target pose mirrored (y -> -y, yaw -> -yaw; see `mirror_targets`), a valid sample of a mirrored world.
        `max_crop` is `augment_images`' (0: colour jitter only).
        """
        obs, goal, targets, context, missing, spacings = [], [], [], [], [], []
        K = self.context_frames
        back_key = {"backward": np.float32(0)} if self.backward_prob > 0 else {}
        back_key |= {"cross": np.float32(0)} if self.cross_prob > 0 else {}
        for i in indices:
            traj_id, t, g = self.pick_goal(int(i), rng)
            off = self.offsets[traj_id]
            spacings.append(self.trajectories[traj_id].spacing)
            negative = self._pick_negative(traj_id, off + t, rng) if self.negative_prob > 0 else None
            cross = self._pick_cross(off + t, rng) if negative is None and self.cross_prob > 0 else None
            swap = (negative is None and cross is None and self.backward_prob > 0 and g > t
                    and rng.uniform() < self.backward_prob)  # fmt: skip
            o = g if swap else t  # the observation's frame
            obs.append(self.frames[off + o])
            if K:
                # after n more blocked tries (a row's "blocked_tries"), the newest n frames are the observation
                n = self.trajectories[traj_id].blocked_tries if not swap else 0
                before = np.concatenate([np.full(min(n, K), o), o - np.arange(1, K - min(n, K) + 1)])
                context.append(self.frames[off + np.maximum(before, 0)])
                missing.append(before < 0)  # before the segment: no such frame (black)
            if swap:  # the goal behind: its path distance is the only target
                goal.append(self.frames[off + t])
                forward = sample_targets(self.trajectories[traj_id], t, g, self.num_waypoints)
                targets.append({**self._negative_targets(0.0), **back_key, "distance": forward["distance"],
                                "negative": np.float32(0), "backward": np.float32(1)})  # fmt: skip
            elif cross is not None:  # another drive's frame nearby: the path length between them is the target
                j, metres = cross
                goal.append(self.frames[j])
                targets.append({**self._negative_targets(metres / self.trajectories[traj_id].spacing), **back_key,
                                "negative": np.float32(0), "cross": np.float32(1)})  # fmt: skip
            elif negative is None:
                goal.append(self.frames[off + g])
                targets.append({**sample_targets(self.trajectories[traj_id], t, g, self.num_waypoints),
                                "negative": np.float32(0), **back_key})  # fmt: skip
            else:
                j, bound = negative
                goal.append(self.frames[j])
                spacing = self.trajectories[traj_id].spacing
                cap = self.max_goal_frames
                if self.negative_max_distance is not None:
                    cap = self.negative_max_distance / spacing
                targets.append({**self._negative_targets(min(bound / spacing, cap)), **back_key})
        # the observation and its context as one (B, 1 + K, S, S, 3) stack: flipped and augmented alike
        obs_arr = np.stack(obs)[:, None] if not K else np.concatenate([np.stack(obs)[:, None], np.stack(context)], 1)
        goal_arr = np.stack(goal)
        if flip_prob > 0:
            for b in np.flatnonzero(rng.uniform(size=len(targets)) < flip_prob):
                obs_arr[b], goal_arr[b] = obs_arr[b, :, :, ::-1], goal_arr[b, :, ::-1]
                targets[b] = mirror_targets(targets[b])
        if augment:
            obs_arr, goal_arr = augment_images(obs_arr, rng, max_crop), augment_images(goal_arr, rng, max_crop)
        if K:  # after augmenting (its draws do not depend on pixels): jitter must not lighten "no such frame"
            gone = np.concatenate([np.zeros((len(missing), 1), bool), np.stack(missing)], 1)  # (B, 1 + K)
            obs_arr[gone] = 0
        B, S = len(targets), self.image_size
        seq_t, _ = preprocess_images(obs_arr.reshape(-1, *obs_arr.shape[2:]), S, self.preprocess)
        seq_t = seq_t.reshape(B, 1 + K, 3, S, S)
        goal_t, _ = preprocess_images(goal_arr, S, self.preprocess)
        stacked = {k: torch.from_numpy(np.stack([t[k] for t in targets])) for k in targets[0]}
        spacing = torch.tensor(spacings, dtype=torch.float32)
        return Batch(seq_t[:, 0], goal_t, stacked, seq_t[:, 1:] if K else None, spacing)

    def _pick_negative(self, traj_id: int, frame: int, rng: np.random.Generator) -> tuple[int, float] | None:
        """(frame index, straight-line metres) of a look-alike goal for observation `frame`, or None (a positive
        sample: not drawn this time, no shared frame, or no frame far enough after a few tries)."""
        group = self.groups[traj_id]
        if group is None or rng.uniform() >= self.negative_prob:
            return None
        candidates = self.group_frames[group]
        for j in candidates[rng.integers(0, len(candidates), size=8)]:
            d = float(np.linalg.norm(self.positions[j] - self.positions[frame]))
            if d >= self.negative_min_distance:
                return int(j), d
        return None

    def _negative_targets(self, bound: float) -> dict[str, np.ndarray]:
        """Targets of a negative sample whose distance is at least `bound` spacings."""
        n = self.num_waypoints
        zeros = np.zeros((n, 4), np.float32)
        return {"waypoints": zeros, "relative_pose": np.zeros(4, np.float32),
                "distance": np.float32(bound), "global_path": zeros.copy(),
                "negative": np.float32(1)}  # fmt: skip


def _frame_of(segments: dict[str, list[tuple[int, int, int]]], name: str, i: int) -> int:
    """The loaded frame index of frame `i` of trajectory folder `name`, given its segments (start, length, loaded
    offset); -1 when it is not loaded (the other split, or a jump cut it away)."""
    for start, n, off in segments.get(name, ()):
        if start <= i < start + n:
            return off + i - start
    return -1


def mirror_targets(targets: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Targets of the left-right mirrored sample: y and sin(yaw) change sign; x, cos(yaw), distance do not.

    Exact for a camera on the robot's centre line (the simulator's is) looking along x.
    """
    out = {}
    for name, value in targets.items():
        if np.ndim(value) == 0:  # the distance and the sample's flags (negative, backward, cross)
            out[name] = value
        else:
            value = np.array(value, copy=True)
            value[..., 1] *= -1
            value[..., 3] *= -1
            out[name] = value
    return out


def augment_images(images: np.ndarray, rng: np.random.Generator, max_crop: float = 0.1) -> np.ndarray:
    """Navigation-safe augmentation of (B, S, S, 3) uint8: small random crops and colour jitter.

    (B, F, S, S, 3) stacks (an observation and its context frames) get one crop and one jitter per sample,
    the same for all F frames. No flips here: a mirrored image needs mirrored labels
    (`NavDataset.batch(flip_prob=...)` does both).
    """
    if images.ndim == 4:
        return augment_images(images[:, None], rng, max_crop)[:, 0]
    B, F, S = images.shape[:3]
    out = np.empty_like(images)
    if not 0 <= max_crop < 0.5:
        raise InvalidInputError(f"max_crop must be in [0, 0.5), got {max_crop}")
    for b in range(B):
        side = int(round(S * (1 - rng.uniform(0, max_crop))))
        y0, x0 = rng.integers(0, S - side + 1, size=2)
        for f in range(F):
            out[b, f] = crop_resize(images[b, f, y0 : y0 + side, x0 : x0 + side], S, "none")
    x = out.astype(np.float32)
    brightness = rng.uniform(-25, 25, size=(B, 1, 1, 1, 1))
    contrast = rng.uniform(0.8, 1.2, size=(B, 1, 1, 1, 1))
    gains = rng.uniform(0.9, 1.1, size=(B, 1, 1, 1, 3))  # white balance
    mean = x.mean(axis=(2, 3, 4), keepdims=True)  # per frame, as for a single image
    x = (x - mean) * contrast + mean + brightness
    x = x * gains
    return np.clip(x, 0, 255).astype(np.uint8)


def parse_root(root: str | Path) -> tuple[Path, float | None]:
    """A `--data` entry ``DIR`` or ``DIR:SPACING`` as (folder, spacing in metres or None)."""
    text = str(root)
    if ":" in text:
        head, tail = text.rsplit(":", 1)
        try:
            return Path(head), float(tail)
        except ValueError:
            pass
    return Path(text), None


def _in_split(name: str, split: str, val_fraction: float) -> bool:
    if split == "all":
        return True
    base = name.split("#")[0]
    is_val = (zlib.crc32(base.encode()) % 10_000) < val_fraction * 10_000
    return is_val if split == "val" else not is_val
