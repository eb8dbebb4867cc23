"""`Policy`: load a PIG-Nav checkpoint and turn (observation, goal) images into metric predictions."""

from __future__ import annotations

import os
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .calibration import DistanceCalibration
from .checkpoint import load_checkpoint, match_state_dict, save_checkpoint
from .config import PigNavConfig
from .errors import ConfigError, InvalidInputError
from .modeling.pignav import PigNavModel
from .precision import WeightsWatch, bfloat16_copy, int8_copy, native_bfloat16
from .preprocess import PreparedImages, preprocess_images
from .units import distance_to_metric, pose4_to_metric

#: Compute dtypes. ``int8`` is dynamic quantization of the encoder's Linear layers (CPU only; `pignav_sdk.precision`).
DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16, "int8": torch.qint8}


@dataclass(frozen=True, eq=False)  # eq=False: comparing numpy fields with == is ambiguous
class StepOutput:
    """What the policy predicts for one observation (or a batch, with a leading dimension B).

    All poses are ``[x, y, yaw]``: metres and radians, in the robot frame at the time the observation
    was taken (x forward, y left, yaw counter-clockwise; ROS REP 103).

    Attributes:
        waypoints: (10, 3) float32 (B x 10 x 3 batched); the next N poses to drive through, one
            `metric_waypoint_spacing` of travel apart in the training data.
        relative_pose: (3,) float32; the goal camera's pose.
        distance: float (B-array batched); metres still to drive along the path to the goal (>= 0); through
            the checkpoint's `distance_calibration` when it has one (`Policy.distance_calibration`).
        global_path: (10, 3) float32; N poses equally spaced in time from now to the goal.
        metric_waypoint_spacing: metres per normalised unit of the checkpoint that made this output.
        stamp: ``time.monotonic()`` when the prediction was made (for `control.CommandWatchdog`).

    `relative_pose`, `distance` and `global_path` are ``None`` if the checkpoint has that head off.
    """

    waypoints: np.ndarray
    relative_pose: np.ndarray | None
    distance: float | np.ndarray | None
    global_path: np.ndarray | None
    metric_waypoint_spacing: float
    stamp: float

    @property
    def batch_size(self) -> int | None:
        """B for a batched output, ``None`` for a single step."""
        return None if self.waypoints.ndim == 2 else self.waypoints.shape[0]

    def __getitem__(self, i: int) -> StepOutput:
        """Element `i` of a batched output, as a single-step output."""
        if self.batch_size is None:
            raise TypeError("this StepOutput is a single step, not a batch")

        def pick(v: Any) -> Any:
            if v is None:
                return None
            return float(v[i]) if v.ndim == 1 else v[i]

        return StepOutput(
            pick(self.waypoints), pick(self.relative_pose), pick(self.distance), pick(self.global_path),
            self.metric_waypoint_spacing, self.stamp,
        )  # fmt: skip


def pad_history(past: list, k: int, missing: Any) -> list:
    """The k context frames t-1 .. t-k (newest first) from the history `past` (newest first); where there are
    fewer, `missing` (a black frame: what the model reads as "no such frame", as `NavDataset` pads a
    trajectory's start). Shared by `Policy.step` and `TopoNavigator`."""
    past = list(past)[:k]
    return past + [missing] * (k - len(past))


def _device_and_dtype(
    device: str | torch.device, dtype: str | torch.dtype
) -> tuple[torch.device, torch.dtype]:
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ConfigError(f"device must be like 'cpu' or 'cuda:0', got {device!r}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device='cuda' was asked for but torch sees no CUDA device; use device='cpu'")
    if isinstance(dtype, str):
        if dtype not in DTYPES:
            raise ConfigError(f"dtype must be one of {list(DTYPES)}, got {dtype!r}")
        dtype = DTYPES[dtype]
    if dtype not in DTYPES.values():
        raise ConfigError(f"dtype must be torch.float32 or torch.bfloat16 (or torch.qint8 for int8), got {dtype}")
    if dtype == torch.qint8 and dev.type != "cpu":
        raise ConfigError(f"dtype='int8' runs on CPU only, got device={device!r}; use dtype='bfloat16' on {dev.type}")
    return dev, dtype


#: bfloat16 copies of models of at most this many GFLOP per step keep their first encoder block in float32, in
#: calls of at most `FLOAT32_FIRST_BLOCK_MAX_BATCH` samples (`step`, small `step_batch` calls; the encoder's
#: rows: late fusion has two per pair). On the bundled checkpoints (0.4 GFLOP) it lowers the worst and the mean
#: waypoint deviation from float32 on every held-out frame set and costs about a tenth of a single step, which
#: per-call overheads dominate; a 64-goal batch is matmul-bound and would take 65% longer, and ViT-B's step
#: about 15% longer (docs/benchmarks.md, "Session 16").
FLOAT32_FIRST_BLOCK_MAX_GFLOP = 2.0
FLOAT32_FIRST_BLOCK_MAX_BATCH = 8


def _float32_blocks(model: torch.nn.Module) -> tuple[int, ...]:
    flops = getattr(model, "flops_per_step", None)
    small = flops is not None and flops() <= FLOAT32_FIRST_BLOCK_MAX_GFLOP * 1e9
    return (0,) if small and len(getattr(model, "blocks", ())) > 1 else ()


class Policy:
    """A PIG-Nav policy: images in, waypoints / goal pose / distance / global path out, in metres.

    Build one with `Policy.from_pretrained` (a bundled name or a checkpoint directory) or
    `Policy.from_config` (random weights, e.g. before training).

    Context: a checkpoint with ``config.context_frames`` = K > 0 also looks at the robot's last K frames.
    `step` keeps them itself (the observations of its last K calls; `reset` at each episode start, `observe`
    for frames seen while something else drove), or takes them as ``context=``; `step_batch` takes them as
    ``context=`` only (none given: no history yet). Checkpoints without context (the paper's
    model, K = 0) keep no history at all.

    Thread safety: `step` and `step_batch` keep no state between calls (apart from the `num_steps`
    counter, which is updated under a lock, and, for a checkpoint with context frames, `step`'s frame
    history: give each robot its own Policy, or pass ``context=``) and only read the model's weights (eval mode,
    `torch.inference_mode`, thread-local autocast), so several threads may call them on one Policy
    at once and get the same results as serial calls. Do not change the weights (training,
    `load_state_dict`) while other threads step. Throughput is better with one thread calling
    `step_batch` on a batch than with many threads calling `step`.

    Precision (`dtype`): ``"float32"`` (default) runs `model` as it is. ``"bfloat16"`` (autocast; fast on CPUs
    with AMX or AVX512-BF16, emulated and slower than float32 elsewhere, which a `RuntimeWarning` says) and
    ``"int8"`` (dynamically quantized encoder Linear layers, CPU only; on CPUs without VNNI torch.ao's kernels,
    less accurate) run a copy of `model` made on first use and remade whenever its weights change in place
    (training, `load_state_dict`); build a new Policy after replacing submodules. `model` itself stays float32.
    Outputs are float32 in every case. `docs/benchmarks.md` gives the speed and the deviations.
    """

    def __init__(
        self,
        model: PigNavModel,
        *,
        device: str | torch.device = "cpu",
        dtype: str | torch.dtype = "float32",
        provenance: dict[str, Any] | None = None,
    ) -> None:
        self.device, self.dtype = _device_and_dtype(device, dtype)
        if self.dtype == torch.bfloat16 and self.device.type == "cpu" and not native_bfloat16():
            warnings.warn(
                "dtype='bfloat16' on a CPU without AMX or AVX512-BF16: oneDNN emulates bfloat16 there, usually "
                "more slowly than float32 (`pignav bench --dtype bfloat16` measures both); use dtype='float32'",
                RuntimeWarning, stacklevel=2,
            )
        self.model = model.to(self.device).eval()
        self.config: PigNavConfig = model.config
        self.provenance = dict(provenance or {})
        self.num_steps = 0
        self._lock = threading.Lock()
        self._fast: tuple[WeightsWatch, torch.nn.Module] | None = None  # bf16 / int8 copy of model
        self._history: list[torch.Tensor] = []  # the last context_frames observations (3, S, S), newest first
        self._episode = 0  # bumped by reset(): a step still in flight from before it does not join the history

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def from_config(
        cls,
        config: PigNavConfig,
        *,
        seed: int | None = 0,
        device: str | torch.device = "cpu",
        dtype: str | torch.dtype = "float32",
    ) -> Policy:
        """A randomly initialised policy (seeded: the same seed gives the same weights)."""
        if not isinstance(config, PigNavConfig):
            raise ConfigError(f"config must be a PigNavConfig, got {type(config).__name__}")
        with torch.random.fork_rng(devices=[]):
            if seed is not None:
                torch.manual_seed(seed)
            model = PigNavModel(config)
        return cls(model, device=device, dtype=dtype, provenance={"init": "random", "seed": seed})

    @classmethod
    def from_pretrained(
        cls,
        name_or_path: str | os.PathLike,
        *,
        device: str | torch.device = "cpu",
        dtype: str | torch.dtype = "float32",
        image_size: int | None = None,
    ) -> Policy:
        """Load a checkpoint directory or a bundled checkpoint by name (see `list_pretrained`).

        Loading is strict and verified: the weights' sha256 must match ``config.json`` and every
        tensor must match the model. `image_size` runs the model at another resolution (the
        positional embedding is interpolated). Pickle files are never loaded.
        """
        ckpt = load_checkpoint(name_or_path)
        config = ckpt.config if image_size is None else ckpt.config.replace(image_size=image_size)
        model = PigNavModel(config)
        resize = config.image_size != ckpt.config.image_size
        state = match_state_dict(
            model, ckpt.state_dict, source=str(ckpt.path), resize_pos_embed_to_model=resize
        )
        model.load_state_dict(state, strict=True)
        provenance = {**ckpt.provenance, "path": str(ckpt.path), "sha256": ckpt.sha256}
        return cls(model, device=device, dtype=dtype, provenance=provenance)

    def save_pretrained(
        self, directory: str | os.PathLike, *, provenance: dict[str, Any] | None = None
    ) -> Path:
        """Write this policy as a checkpoint directory (``config.json`` + ``model.safetensors``)."""
        prov = {k: v for k, v in self.provenance.items() if k not in ("path", "sha256")}
        prov.update(provenance or {})
        return save_checkpoint(directory, self.config, self.model.state_dict(), provenance=prov,
                               num_parameters=self.model.num_parameters())  # fmt: skip

    # -- properties -----------------------------------------------------------------------------

    @property
    def metric_waypoint_spacing(self) -> float:
        """Metres per normalised unit of the model's outputs."""
        return self.config.metric_waypoint_spacing

    @property
    def distance_calibration(self) -> DistanceCalibration | None:
        """The calibration applied to every predicted ``distance`` (from the checkpoint's config; see
        `pignav_sdk.calibration`), or None: the distance head's own metres. Set it to None for the raw head, or
        to a `DistanceCalibration` (`save_pretrained` then writes it into the checkpoint)."""
        return self.config.distance_calibration

    @distance_calibration.setter
    def distance_calibration(self, value: DistanceCalibration | dict | None) -> None:
        config = self.config.replace(distance_calibration=value)  # validated (a dict is parsed)
        self.config = self.model.config = config

    @property
    def image_size(self) -> int:
        """Side of the square model input, pixels."""
        return self.config.image_size

    def __repr__(self) -> str:
        c = self.config
        return (
            f"Policy(size={c.size!r}, image_size={c.image_size}, patch_size={c.patch_size}, "
            f"fusion={c.fusion!r}, "
            + (f"goal_embed={c.goal_embed!r}, " if c.goal_embed != "image" else "")
            + (f"context_frames={c.context_frames}, " if c.context_frames else "")
            + f"params={self.model.num_parameters():,}, device={self.device}, "
            f"dtype={self.dtype})"
        )

    # -- inference ------------------------------------------------------------------------------

    @property
    def context_frames(self) -> int:
        """K, the past frames the checkpoint looks at besides the observation (0: none, the paper's model)."""
        return self.config.context_frames

    def reset(self) -> None:
        """Start a new episode: zeroes `num_steps` and forgets the frame history (context checkpoints only keep
        one; the next `step` sees no history, black context frames, as an episode's first frame in training)."""
        with self._lock:
            self.num_steps = 0
            self._history = []
            self._episode += 1

    def observe(self, obs: Any, *, color_order: str = "rgb") -> None:
        """Add a camera frame to the history without predicting, for frames the robot saw while something
        else drove (a tele-operator, a recovery behaviour), so that the next `step`'s context is the robot's
        real last frames. A no-op for checkpoints without context frames."""
        if not self.context_frames:
            return
        with self._lock:
            episode = self._episode
        x, batched = self.preprocess(obs, name="obs", color_order=color_order)
        if batched:
            raise InvalidInputError(f"observe takes one frame, got a batch of {x.shape[0]}")
        self._remember(x[0], episode)

    def _remember(self, frame: torch.Tensor, episode: int) -> None:
        with self._lock:
            if episode == self._episode:  # not a frame of an episode `reset` has ended meanwhile
                self._history = [frame, *self._history][: self.context_frames]

    def _missing_frame(self, obs_t: torch.Tensor) -> torch.Tensor:
        """(3, S, S): a black frame as preprocessing leaves it, the context frame for "no such frame"."""
        return self.model.missing_frame[0, 0].to(obs_t.device, obs_t.dtype).expand(obs_t.shape[1:])

    def _context(self, obs_t: torch.Tensor, context: Any, color_order: str, batch: int | None,
                 past: list[torch.Tensor] | None = None) -> torch.Tensor | None:  # fmt: skip
        """The (B, K, 3, S, S) context tensor for `predict_normalized`: from `context` (K frames, newest first;
        batched: a (B, K, ...) stack or a list of B such), or from `past` (the history) for `step`."""
        K = self.context_frames
        if not K:
            if context is not None:
                raise InvalidInputError(
                    "context: this checkpoint takes no context frames (config.context_frames = 0); leave it out"
                )
            return None
        if context is None:
            if batch is not None:
                return None  # the model's own default: no history (every context frame missing)
            return torch.stack(pad_history(past or [], K, self._missing_frame(obs_t)))[None]
        if isinstance(context, torch.Tensor) and context.ndim == (5 if batch is not None else 4):
            frames = list(context.flatten(0, 1)) if batch is not None else list(context)
        elif isinstance(context, np.ndarray) and context.ndim == (5 if batch is not None else 4):
            frames = list(context.reshape(-1, *context.shape[-3:]))
        elif isinstance(context, list | tuple) and batch is None:
            frames = list(context)
        elif isinstance(context, list | tuple) and all(isinstance(i, list | tuple) and len(i) == K for i in context):
            frames = [f for item in context for f in item]
        else:
            frames = None
        n = K if batch is None else K * batch
        if frames is None or len(frames) != n:
            want = (f"{K} frames (t-1 .. t-{K}, newest first)" if batch is None
                    else f"{batch} x {K} frames (a ({batch}, {K}, H, W, 3) array, or {batch} lists of {K} images)")
            got = type(context).__name__ if frames is None else f"{len(frames)} frames"
            raise InvalidInputError(f"context: this checkpoint takes {want}, got {got}")
        x, _ = preprocess_images(
            frames, self.config.image_size, self.config.preprocess, name="context", color_order=color_order
        )
        return x.to(self.device).reshape(1 if batch is None else batch, K, *x.shape[1:])

    def preprocess(
        self, images: Any, *, name: str = "image", color_order: str = "rgb"
    ) -> tuple[torch.Tensor, bool]:
        """Images -> ((B, 3, S, S) model input on the policy's device, whether input was a batch).

        `PreparedImages` (from `prepare`) pass through without being preprocessed again.
        """
        if isinstance(images, PreparedImages):
            c = self.config
            if images.image_size != c.image_size or images.preprocess != c.preprocess:
                raise InvalidInputError(
                    f"{name}: these PreparedImages were made for {images.image_size} px input with "
                    f"{images.preprocess}, but this policy takes {c.image_size} px with {c.preprocess}; "
                    "prepare them with this policy (policy.prepare(images))"
                )
            return images.tensor.to(self.device), images.batched
        x, batched = preprocess_images(
            images, self.config.image_size, self.config.preprocess, name=name, color_order=color_order
        )
        return x.to(self.device), batched

    def prepare(self, images: Any, *, color_order: str = "rgb") -> PreparedImages:
        """Preprocess images once for repeated use as ``obs`` or ``goal`` in `step` / `step_batch`.

        For images scored many times (a topological map's nodes, a fixed goal): one observation
        against 64 prepared goals skips 64 crops and resizes per call. A single image gives a
        single-image `PreparedImages`, a list or batch a batched one (index it to pick some).
        """
        x, batched = preprocess_images(
            images, self.config.image_size, self.config.preprocess, name="images", color_order=color_order
        )
        return PreparedImages(x, self.config.image_size, self.config.preprocess, batched)

    def predict_normalized(
        self, obs: torch.Tensor, goal: torch.Tensor, context: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        """Preprocessed (B, 3, S, S) tensors (and (B, K, 3, S, S) context, for a checkpoint with context
        frames) -> the model's raw outputs (normalised units, float32)."""
        model = self._inference_model()
        with torch.inference_mode():
            if self.dtype == torch.bfloat16:
                with torch.autocast(self.device.type, dtype=torch.bfloat16):
                    out = model(obs, goal, context)
            else:
                out = model(obs, goal, context)
            return {k: v.float() for k, v in out.items()}

    def _inference_model(self) -> torch.nn.Module:
        """`self.model` in float32; otherwise its bf16 / int8 copy, rebuilt when the model's weights change."""
        if self.dtype == torch.float32:
            return self.model
        fast = self._fast
        if fast is None or fast[0].changed():
            with self._lock:
                fast = self._fast
                if fast is None or fast[0].changed():
                    if self.dtype == torch.qint8:
                        copy_ = int8_copy(self.model)
                    else:  # the heads' one-row matmuls: faster and ~50x closer to float32 in float32;
                        # the patch embedding: the pixels' rounding to bf16 is ~40% of the copy's deviation
                        copy_ = bfloat16_copy(self.model, heads_in_float32=True, embed_in_float32=True,
                                              float32_blocks=_float32_blocks(self.model),
                                              float32_blocks_max_batch=FLOAT32_FIRST_BLOCK_MAX_BATCH)  # fmt: skip
                    fast = self._fast = (WeightsWatch(self.model), copy_)
        return fast[1]

    def step(self, obs: Any, goal: Any, *, context: Any = None, color_order: str = "rgb") -> StepOutput:
        """Predict for one observation and one goal image.

        Args:
            obs: the robot's current camera frame (any accepted image form; RGB uint8 H x W x 3 is
                canonical, see `pignav_sdk.preprocess`).
            goal: an image taken at the goal.
            context: only for a checkpoint with ``context_frames`` = K > 0: the robot's frames at t-1 .. t-K
                (a list of K images, newest first; a black image for a frame the robot does not have),
                instead of the policy's own history (the observations of its last K `step` / `observe` calls
                since `reset`; where there are fewer, black frames, "no such frame", as the training data pads
                a trajectory's start). Either way, `obs` joins the history.
            color_order: ``"bgr"`` for frames straight from OpenCV (obs, goal and context alike).

        Returns:
            A single-step `StepOutput` (metres, radians, robot frame at observation time).
        """
        obs_t, obs_batched = self.preprocess(obs, name="obs", color_order=color_order)
        goal_t, goal_batched = self.preprocess(goal, name="goal", color_order=color_order)
        if obs_batched or goal_batched:
            raise InvalidInputError(
                f"step takes one obs and one goal image, got a batch of {obs_t.shape[0]} obs and "
                f"{goal_t.shape[0]} goals; use step_batch for batches"
            )
        episode, past = 0, None
        if self.context_frames:  # checkpoints without context keep no history: nothing to read or lock
            with self._lock:
                episode, past = self._episode, list(self._history)
        context_t = self._context(obs_t, context, color_order, None, past)
        out = self._to_output(self.predict_normalized(obs_t, goal_t, context_t))[0]
        if self.context_frames:
            self._remember(obs_t[0], episode)
        with self._lock:
            self.num_steps += 1
        return out

    def step_batch(self, obs: Any, goal: Any, *, context: Any = None, color_order: str = "rgb") -> StepOutput:
        """Predict for a batch: B observations and B goals, or one of either against B of the other.

        One observation against many goals (and vice versa) is what topological-map localisation
        needs; the single image is broadcast without being preprocessed twice.

        `context` (checkpoints with ``context_frames`` = K > 0 only): the observations' frames t-1 .. t-K, a
        (Bo, K, ...) stack or a list of Bo lists of K images (Bo: the number of observations); broadcast with
        them. None: no history yet (black frames). `step_batch` neither reads nor adds to `step`'s history.

        Returns:
            A batched `StepOutput`: every field has a leading dimension B.
        """
        obs_t, _ = self.preprocess(obs, name="obs", color_order=color_order)
        goal_t, _ = self.preprocess(goal, name="goal", color_order=color_order)
        Bo, Bg = obs_t.shape[0], goal_t.shape[0]
        context_t = self._context(obs_t, context, color_order, Bo)
        if Bo != Bg:
            if Bo == 1:
                obs_t = obs_t.expand(Bg, -1, -1, -1)
                if context_t is not None:
                    context_t = context_t.expand(Bg, -1, -1, -1, -1)
            elif Bg == 1:
                goal_t = goal_t.expand(Bo, -1, -1, -1)
            else:
                raise InvalidInputError(
                    f"step_batch got {Bo} observations and {Bg} goals; pass equal numbers, or one of either"
                )
        return self._to_output(self.predict_normalized(obs_t, goal_t, context_t))

    def _distance(self, normalized: np.ndarray, spacing: float) -> np.ndarray:
        metres = distance_to_metric(normalized, spacing)
        cal = self.config.distance_calibration
        return metres if cal is None else cal(metres)

    def _to_output(self, out: dict[str, torch.Tensor]) -> StepOutput:
        s = self.metric_waypoint_spacing
        np_out = {k: v.cpu().numpy() for k, v in out.items()}
        return StepOutput(
            waypoints=pose4_to_metric(np_out["waypoints"], s),
            relative_pose=pose4_to_metric(np_out["relative_pose"], s) if "relative_pose" in np_out else None,
            distance=self._distance(np_out["distance"], s) if "distance" in np_out else None,
            global_path=pose4_to_metric(np_out["global_path"], s) if "global_path" in np_out else None,
            metric_waypoint_spacing=s,
            stamp=time.monotonic(),
        )
