"""Configuration dataclasses, validated on construction and serialised to / from JSON.

`PigNavConfig` is everything a checkpoint needs besides its weights: the model's shape, the image
preprocessing its weights expect, and the metric scale of its outputs (`metric_waypoint_spacing`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

from .calibration import DistanceCalibration
from .errors import ConfigError

#: Size presets: (width, depth, num_heads). `base` is ViT-B/16, the paper's model.
SIZE_PRESETS: dict[str, tuple[int, int, int]] = {
    "tiny": (192, 12, 3),
    "small": (384, 12, 6),
    "base": (768, 12, 12),
}

#: Output heads, in the order the model computes them. `waypoints` is always on.
HEAD_NAMES: tuple[str, ...] = ("waypoints", "relative_pose", "distance", "global_path")

FUSIONS = ("early", "late")
GOAL_EMBEDS = ("image", "pair")

#: Most past frames a model may take as context (`PigNavConfig.context_frames`).
MAX_CONTEXT_FRAMES = 8


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def _is_number(value: Any) -> bool:
    """A real, finite number (bool excluded)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _floats(value: Any, name: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a sequence of 3 numbers (R, G, B), got {value!r}") from None
    _require(all(math.isfinite(v) for v in out), f"{name} values must be finite, got {out}")
    return out


def _from_dict(cls: type, data: dict[str, Any], where: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a JSON object, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}; known fields are {sorted(names)}")
    return cls(**data)


@dataclass(frozen=True)
class PreprocessConfig:
    """How camera frames become model input (the same for training and inference).

    Frames are centre-cropped to the model's (square) aspect ratio, resized with OpenCV to
    `image_size` x `image_size`, scaled to [0, 1] and normalised per channel with `mean` / `std` (RGB).
    """

    mean: tuple[float, float, float] = (0.485, 0.456, 0.406)
    std: tuple[float, float, float] = (0.229, 0.224, 0.225)
    crop: str = "center"  # "center" (crop to aspect ratio, then resize) or "none" (stretch)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _floats(self.mean, "preprocess.mean"))
        object.__setattr__(self, "std", _floats(self.std, "preprocess.std"))
        _require(len(self.mean) == 3, f"preprocess.mean needs 3 values (R, G, B), got {len(self.mean)}")
        _require(len(self.std) == 3, f"preprocess.std needs 3 values (R, G, B), got {len(self.std)}")
        _require(all(s > 0 for s in self.std), f"preprocess.std must be > 0, got {self.std}")
        _require(
            self.crop in ("center", "none"), f"preprocess.crop must be 'center' or 'none', got {self.crop!r}"
        )

    def to_dict(self) -> dict[str, Any]:
        return {"mean": list(self.mean), "std": list(self.std), "crop": self.crop}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PreprocessConfig:
        return _from_dict(cls, data, "preprocess")


@dataclass(frozen=True)
class PigNavConfig:
    """A PIG-Nav model: early-fusion ViT encoder, MLP heads, preprocessing and output scale.

    Args:
        size: ``"tiny"`` (192 wide, 12 deep, 3 heads), ``"small"`` (384/12/6), ``"base"`` (768/12/12,
            ViT-B/16, the paper's model) or ``"custom"``. A preset fills `width`, `depth` and `num_heads`
            when they are left as ``None``; explicit values override it.
        image_size: side of the square model input in pixels; a multiple of `patch_size`.
        patch_size: side of a square patch in pixels.
        fusion: ``"early"`` (the paper: one encoder over the tokens of both images) or ``"late"``
            (the ablation: each image encoded alone, the two CLS outputs combined).
        goal_embed: how the goal's tokens are made. ``"image"`` (default, the paper's): the goal image alone,
            through the patch embedding the observation uses. ``"pair"``: the goal and the observation stacked
            as six channels, through a convolutional stem (log2(patch_size) 3x3 stride-2 convolutions with
            BatchNorm and ReLU, then a 1x1 projection; ViNT's goal encoder also sees the pair), so each goal
            token compares the two images at the pixel level from the first step. Trained from scratch on this
            project's CPU budgets, only the pair embedding learned to tell two views apart (docs/training.md,
            "Session 31"). Needs a power-of-two `patch_size` and early fusion; ViT weights of such a patch size
            (MAE / timm, patch 16) initialise everything but the stem.
        heads: enabled output heads; ``("waypoints",)`` is the paper's "waypoint only" ablation.
        num_waypoints: N, the number of waypoints and of global-path poses (10 in the paper).
        head_hidden: hidden width of each head's MLP.
        layer_scale: initial LayerScale value (DINOv2-style blocks), or ``None`` for plain blocks.
        metric_waypoint_spacing: metres per normalised unit; the model predicts positions in
            multiples of this spacing and only the SDK converts to metres.
        context_frames: K >= 0 past frames the model sees beside the observation (the robot's own
            frames at t-1 .. t-K, one `metric_waypoint_spacing` of travel apart in the training data; ViNT /
            NoMaD-style context). Each enters as its difference from the observation, patch-embedded and
            added to the observation's tokens, and through two numbers per frame (how much it differs from
            the observation and from black) that tell a blocked move (a real frame, no change) from no
            history yet (a black frame). 0 (default) is the paper's model: one observation.
        distance_calibration: a `DistanceCalibration` (or its dict) that `Policy` applies to every predicted
            distance, fitted by `pignav calibrate`; ``None`` (default): the distance head's own metres.
    """

    size: str = "tiny"
    image_size: int = 224
    patch_size: int = 16
    width: int | None = None
    depth: int | None = None
    num_heads: int | None = None
    mlp_ratio: float = 4.0
    fusion: str = "early"
    goal_embed: str = "image"
    heads: tuple[str, ...] = HEAD_NAMES
    num_waypoints: int = 10
    head_hidden: int = 256
    layer_scale: float | None = None
    metric_waypoint_spacing: float = 0.25
    preprocess: PreprocessConfig = field(default_factory=PreprocessConfig)
    context_frames: int = 0
    distance_calibration: DistanceCalibration | None = None

    def __post_init__(self) -> None:
        _require(
            self.size in (*SIZE_PRESETS, "custom"),
            f"size must be one of {[*SIZE_PRESETS, 'custom']}, got {self.size!r}",
        )
        if self.size in SIZE_PRESETS:
            w, d, h = SIZE_PRESETS[self.size]
            for name, default in (("width", w), ("depth", d), ("num_heads", h)):
                if getattr(self, name) is None:
                    object.__setattr__(self, name, default)
        for name in ("width", "depth", "num_heads"):
            _require(
                getattr(self, name) is not None,
                f"{name} must be set when size='custom' (or pick a preset: {list(SIZE_PRESETS)})",
            )
        ints = ("image_size", "patch_size", "width", "depth", "num_heads", "num_waypoints", "head_hidden")
        for name in ints:
            value = getattr(self, name)
            _require(
                isinstance(value, int) and not isinstance(value, bool) and value > 0,
                f"{name} must be a positive integer, got {value!r}",
            )
        _require(
            self.image_size % self.patch_size == 0,
            f"image_size ({self.image_size}) must be a multiple of patch_size ({self.patch_size})",
        )
        _require(
            self.width % self.num_heads == 0,
            f"width ({self.width}) must be divisible by num_heads ({self.num_heads})",
        )
        _require(
            _is_number(self.mlp_ratio) and self.mlp_ratio > 0,
            f"mlp_ratio must be a number > 0, got {self.mlp_ratio!r}",
        )
        _require(self.fusion in FUSIONS, f"fusion must be one of {FUSIONS}, got {self.fusion!r}")
        _require(self.goal_embed in GOAL_EMBEDS, f"goal_embed must be one of {GOAL_EMBEDS}, got {self.goal_embed!r}")
        _require(
            self.goal_embed != "pair" or (self.patch_size >= 2 and self.patch_size & (self.patch_size - 1) == 0),
            f"goal_embed='pair' needs a power-of-two patch_size >= 2 (its stem halves the image log2(patch_size) "
            f"times), got patch_size={self.patch_size}; use e.g. patch_size 8 or 16, or goal_embed='image'",
        )
        _require(
            self.goal_embed != "pair" or self.fusion == "early",
            "goal_embed='pair' shows the goal's tokens the observation, so late fusion would no longer encode each "
            "image alone (the ablation it stands for); use fusion='early' with it",
        )
        _require(
            isinstance(self.heads, list | tuple),
            f"heads must be a list or tuple of head names (e.g. ('waypoints',)), got {self.heads!r}",
        )
        heads = tuple(self.heads)
        object.__setattr__(self, "heads", heads)
        unknown = [h for h in heads if h not in HEAD_NAMES]
        _require(not unknown, f"unknown head(s) {unknown}; choose from {HEAD_NAMES}")
        _require("waypoints" in heads, "heads must include 'waypoints' (the policy's action)")
        _require(len(set(heads)) == len(heads), f"heads must not repeat, got {heads}")
        object.__setattr__(self, "heads", tuple(h for h in HEAD_NAMES if h in heads))
        _require(
            self.layer_scale is None or (_is_number(self.layer_scale) and self.layer_scale > 0),
            f"layer_scale must be None or a number > 0, got {self.layer_scale!r}",
        )
        _require(
            _is_number(self.metric_waypoint_spacing) and self.metric_waypoint_spacing > 0,
            "metric_waypoint_spacing must be a finite number > 0 (metres), "
            f"got {self.metric_waypoint_spacing!r}",
        )
        _require(
            isinstance(self.context_frames, int) and not isinstance(self.context_frames, bool)
            and 0 <= self.context_frames <= MAX_CONTEXT_FRAMES,
            f"context_frames must be an integer in 0..{MAX_CONTEXT_FRAMES} (past frames the model sees), "
            f"got {self.context_frames!r}",
        )  # fmt: skip
        if isinstance(self.preprocess, dict):
            object.__setattr__(self, "preprocess", PreprocessConfig.from_dict(self.preprocess))
        _require(
            isinstance(self.preprocess, PreprocessConfig),
            f"preprocess must be a PreprocessConfig, got {type(self.preprocess).__name__}",
        )
        if self.distance_calibration is not None:
            object.__setattr__(self, "distance_calibration", DistanceCalibration.from_dict(self.distance_calibration))
            _require(
                "distance" in self.heads,
                "distance_calibration is set but the distance head is off; drop the calibration or enable the head",
            )

    @property
    def grid_size(self) -> int:
        """Patches per image side."""
        return self.image_size // self.patch_size

    @property
    def num_patches(self) -> int:
        """Patches per image."""
        return self.grid_size**2

    def replace(self, **changes: Any) -> PigNavConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        data["heads"] = list(self.heads)
        data["preprocess"] = self.preprocess.to_dict()
        if self.context_frames == 0:  # the paper's model: config.json as before context existed
            del data["context_frames"]
        if self.goal_embed == "image":  # likewise before the pair embedding
            del data["goal_embed"]
        if self.distance_calibration is None:  # likewise before calibrations
            del data["distance_calibration"]
        else:
            data["distance_calibration"] = self.distance_calibration.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PigNavConfig:
        if not isinstance(data, dict):
            raise ConfigError(f"config: expected a JSON object, got {type(data).__name__}")
        data = dict(data)
        if isinstance(data.get("heads"), list):
            data["heads"] = tuple(data["heads"])
        if "preprocess" in data:
            data["preprocess"] = PreprocessConfig.from_dict(data["preprocess"])
        return _from_dict(cls, data, "config")

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_json(cls, text: str) -> PigNavConfig:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"config is not valid JSON: {exc}") from None
        return cls.from_dict(data)
