"""Training and fine-tuning: AdamW, warm-up + cosine, bfloat16 autocast, checkpoints, resume.

Every checkpoint the trainer writes is a normal `save_pretrained` directory (so `Policy.from_pretrained`
loads it) with the trainer's own state beside it::

    OUT/last/              config.json, model.safetensors, optimizer.pt, trainer_state.json
    OUT/epoch_003/         config.json, model.safetensors (one per finished epoch)
    OUT/log.jsonl          one JSON line per logged step and per validation

``optimizer.pt`` holds only tensors and plain containers and is read back with
``torch.load(weights_only=True)``. Batches are a pure function of (seed, epoch, batch number), so a run
killed and resumed with `resume=True` continues exactly where the last save left it.
"""

from __future__ import annotations

import contextlib
import json
import math
import numbers
import operator
import os
import shlex
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn.attention import SDPBackend, sdpa_kernel

from ..checkpoint import code_version, load_checkpoint, match_state_dict, save_checkpoint
from ..config import GOAL_EMBEDS, MAX_CONTEXT_FRAMES, PigNavConfig
from ..errors import ConfigError
from ..modeling.pignav import PigNavModel
from ..precision import cpu_features
from ..vit_import import load_vit_weights
from .dataset import NavDataset, data_camera, parse_root
from .losses import check_loss_weights, check_pose_weights, check_waypoint_weights, pignav_loss


@dataclass
class TrainConfig:
    """Options of a training run (serialised into the checkpoints' provenance)."""

    data: list[str]
    out: str
    epochs: int = 10
    batch_size: int = 64
    lr: float = 3e-4
    weight_decay: float = 0.05
    warmup_steps: int = 200
    clip_grad: float = 1.0
    bf16: str = "auto"  # "auto" | "on" | "off"
    seed: int = 0
    val_fraction: float | None = None  # share of data's trajectories held out (None: 0.05, or 0 with val_data)
    val_samples: int = 1024
    val_data: list[str] | None = None  # validate on every trajectory of these folders; `data` is then trained in full
    max_goal_frames: int = 40
    augment: bool = True
    max_crop: float = 0.1  # random crops keep 1 - U(0, max_crop) of the side (0: colour jitter only)
    flip_prob: float = 0.0  # share of samples mirrored left-right, images and labels together
    negative_prob: float = 0.0  # share of samples whose goal is a look-alike place elsewhere (distance head only)
    negative_min_distance: float = 3.0  # metres (straight line) such a goal is at least from the observation
    negative_max_distance: float | None = None  # metres: cap of a negative's lower bound (None: max_goal_frames)
    backward_prob: float = 0.0  # share of the other samples read backward (images swapped; distance head only)
    cross_prob: float = 0.0  # share of the other samples with another drive's nearby frame as goal (pairs.json)
    loss_weights: dict[str, float] = field(default_factory=dict)
    waypoint_weights: list[float] | None = None  # one weight per waypoint in the waypoints term (None: all 1)
    pose_weights: list[float] | None = None  # x, y, cos, sin inside every pose term (None: all 1, the paper)
    steps_per_epoch: int | None = None  # None: one pass over the training frames
    max_steps: int | None = None  # stop (and save) after this many optimizer steps in total
    save_every: int = 500  # also save OUT/last every this many steps
    log_every: int = 20
    init: str | None = None  # bundled name, checkpoint dir, or a MAE/timm/DINOv2 .pth/.safetensors
    context_frames: int | None = None  # give an init checkpoint without context K past frames (None: as it is)
    threads: int | None = None
    spacing: float | None = None  # the trained model's metric_waypoint_spacing, metres (None: the init's / config's)
    goal_embed: str | None = None  # "pair": give an init checkpoint the pair goal embedding (None: as it is)
    like: str | None = None  # the checkpoint whose shape a random-weights model took (`pignav train --like`; a record)

    def __post_init__(self) -> None:
        if self.spacing is not None and (isinstance(self.spacing, bool) or not isinstance(self.spacing, numbers.Real)
                                         or not 0 < self.spacing < math.inf):
            raise ConfigError(f"spacing must be a number of metres > 0, got {self.spacing!r}")
        if not self.data:
            raise ConfigError("data: give at least one dataset folder")
        for name in ("epochs", "batch_size", "save_every", "log_every"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.bf16 not in ("auto", "on", "off"):
            raise ConfigError(f"bf16 must be 'auto', 'on' or 'off', got {self.bf16!r}")
        if not 0 <= self.max_crop < 0.5:
            raise ConfigError(f"max_crop must be in [0, 0.5), got {self.max_crop}")
        if not 0 <= self.flip_prob <= 1:
            raise ConfigError(f"flip_prob must be in [0, 1], got {self.flip_prob}")
        if not 0 <= self.negative_prob <= 1:
            raise ConfigError(f"negative_prob must be in [0, 1], got {self.negative_prob}")
        if not 0 <= self.backward_prob <= 1:
            raise ConfigError(f"backward_prob must be in [0, 1], got {self.backward_prob}")
        if not 0 <= self.cross_prob <= 1:
            raise ConfigError(f"cross_prob must be in [0, 1], got {self.cross_prob}")
        if not self.negative_min_distance > 0:
            raise ConfigError(f"negative_min_distance must be > 0 metres, got {self.negative_min_distance}")
        if self.val_data is not None:
            self._check_val_data()
        elif self.val_fraction is None:
            self.val_fraction = 0.05
        if not 0 <= self.val_fraction < 1:
            raise ConfigError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if self.waypoint_weights is not None:
            self.waypoint_weights = list(check_waypoint_weights(self.waypoint_weights))
        if self.pose_weights is not None:
            self.pose_weights = list(check_pose_weights(self.pose_weights))
        self.loss_weights = check_loss_weights(self.loss_weights)
        if self.context_frames is not None and not (
            isinstance(self.context_frames, int) and not isinstance(self.context_frames, bool)
            and 0 <= self.context_frames <= MAX_CONTEXT_FRAMES
        ):  # fmt: skip
            raise ConfigError(
                f"context_frames must be an integer in 0..{MAX_CONTEXT_FRAMES}, got {self.context_frames!r}"
            )
        if self.goal_embed is not None and self.goal_embed not in GOAL_EMBEDS:
            raise ConfigError(f"goal_embed must be None or one of {GOAL_EMBEDS}, got {self.goal_embed!r}")


    def _check_val_data(self) -> None:
        """`val_data` as a list of distinct existing folders, none of them trained on; `val_fraction` 0."""
        given = [self.val_data] if isinstance(self.val_data, (str, Path)) else self.val_data
        self.val_data = list(dict.fromkeys(str(v) for v in given))  # a folder given twice counts once
        if not self.val_data:
            raise ConfigError("val_data (--val-data): give at least one dataset folder, or None to hold out "
                              "val_fraction of data's trajectories")  # fmt: skip
        if self.val_fraction:
            raise ConfigError("val_fraction (--val-fraction) holds out a share of data for validation, val_data "
                              "(--val-data) validates on other folders: give one of them")  # fmt: skip
        self.val_fraction = 0.0
        missing = [v for v in self.val_data if not parse_root(v)[0].is_dir()]
        if missing:
            raise ConfigError(f"val_data (--val-data): {missing} is not a folder; give GNM-layout dataset folders "
                              "(<traj>/<i>.jpg + traj_data.pkl), as for --data")  # fmt: skip
        trained = {parse_root(d)[0].resolve() for d in self.data}
        shared = [v for v in self.val_data if parse_root(v)[0].resolve() in trained]
        if shared:
            raise ConfigError(
                f"val_data (--val-data) {shared} is also in data: a validation set must be one the model is not "
                "trained on (drop it from --data, or leave --val-data unset to hold out a share of --data)"
            )


def _use_bf16(mode: str, device: torch.device) -> bool:
    if mode != "auto":
        return mode == "on"
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    # native bf16 only (AMX tiles or AVX512-BF16): with AMX the bundled models were trained in bf16 autocast, with
    # AVX512-BF16 alone it ran at 2.22x float32's speed (session 32), without either unit at 0.42x (emulated;
    # docs/training.md, "Speed on a CPU")
    return cpu_features()["native_bfloat16"]


def _lr_factor(step: int, warmup: int, total: int) -> float:
    if step < warmup:
        return (step + 1) / warmup
    progress = min(1.0, (step - warmup) / max(1, total - warmup))
    return 0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * progress))


def build_model(
    model_config: PigNavConfig | None, init: str | None, context_frames: int | None = None,
    goal_embed: str | None = None,
) -> tuple[PigNavModel, dict[str, Any]]:
    """The model to train: from a checkpoint (`init` name/dir), a foreign ViT (`init` .pth), or random.

    `context_frames` (with a checkpoint `init` that has none) adds that many context frames to it; the new
    `context_embed` and `motion_embed` start at zero output, so the model starts out computing exactly what the
    checkpoint does. `goal_embed="pair"` (with a checkpoint `init` that has the image embedding) adds the pair
    embedding's stem at its initialisation: the goal's tokens then come from it, everything else from the
    checkpoint."""
    if model_config is not None and context_frames is not None:
        model_config = model_config.replace(context_frames=context_frames)
    if model_config is not None and goal_embed is not None:
        model_config = model_config.replace(goal_embed=goal_embed)
    if init and Path(init).suffix in (".pth", ".pt", ".safetensors", ".bin") and Path(init).is_file():
        if model_config is None:
            raise ConfigError("initialising from a ViT weights file needs a model config (--size etc.)")
        model = PigNavModel(model_config)
        report = load_vit_weights(model, init)
        return model, {"init": f"vit:{report.format}", "init_file": str(init)}
    if init:
        ckpt = load_checkpoint(init)
        config = ckpt.config
        dropped = config.distance_calibration is not None
        if dropped:  # fitted to the init's distance head, which training changes: refit with `pignav calibrate`
            config = config.replace(distance_calibration=None)
            print(f"note: {init} carries a distance calibration; it is dropped (training changes the head it was "
                  "fitted to): fit a new one with `pignav calibrate` after training", file=sys.stderr)
        if model_config is not None and model_config.image_size != config.image_size:
            config = config.replace(image_size=model_config.image_size)
        state = dict(ckpt.state_dict)
        added = context_frames is not None and context_frames != config.context_frames
        if added:
            if config.context_frames:
                raise ConfigError(
                    f"{init} already takes {config.context_frames} context frames; it cannot be changed to "
                    f"{context_frames} (leave --context-frames out to keep them)"
                )
            config = config.replace(context_frames=context_frames)
        stem_added = goal_embed is not None and goal_embed != config.goal_embed
        if stem_added:
            if config.goal_embed == "pair":
                raise ConfigError(
                    f"{init} has the pair goal embedding; it cannot be taken away (leave --goal-embed out to keep it)"
                )
            try:
                config = config.replace(goal_embed=goal_embed)
            except ConfigError as exc:
                raise ConfigError(f"{init} cannot be given the pair goal embedding: {exc} (a checkpoint's patch "
                                  "size cannot change; train a new model with --patch-size 8 or 16)") from None
        model = PigNavModel(config)
        new = (("context_embed.", "motion_embed.") if added else ()) + (("pair_embed.",) if stem_added else ())
        if new:  # the new layers, at their initialisation
            state.update({k: v for k, v in model.state_dict().items() if k.startswith(new)})
        resize = config.image_size != ckpt.config.image_size  # otherwise every tensor must match exactly
        state = match_state_dict(model, state, source=str(ckpt.path), resize_pos_embed_to_model=resize)
        model.load_state_dict(state)
        prov = {"init": str(init), "init_sha256": ckpt.sha256}
        if isinstance(ckpt.provenance.get("camera"), dict):
            prov["init_camera"] = ckpt.provenance["camera"]  # (`Trainer` records it where the data has none)
        if added:
            prov["context_frames_added"] = context_frames
        if stem_added:
            prov["goal_embed_added"] = goal_embed
        if dropped:
            prov["distance_calibration_dropped"] = True
        return model, prov
    if model_config is None:
        raise ConfigError("give a model config or an init checkpoint")
    return PigNavModel(model_config), {"init": "random"}


def record_camera(provenance: dict[str, Any], data: list[str]) -> None:
    """Set ``provenance["camera"]``: the camera the `data` was recorded with (`data_camera`), else the init
    checkpoint's (``provenance["init_camera"]``, which `build_model` leaves and this removes); the demo renders a
    checkpoint's own camera (`pignav_demo.benchmark.policy_camera`)."""
    camera, cameras = data_camera(data)
    if len(cameras) > 1:
        provenance["data_cameras"] = cameras
        print(f"warning: the --data folders were recorded with {len(cameras)} different cameras; the checkpoint "
              "records them as data_cameras and no single camera", file=sys.stderr)
    init_camera = provenance.pop("init_camera", None)
    if camera is None and not cameras:
        camera = init_camera  # data without a camera of its own: fine-tuning keeps the init's
    if camera is not None:
        provenance["camera"] = camera


def record_code(provenance: dict[str, Any], *, resuming: bool) -> None:
    """Set ``provenance["code"]``, the code that starts a run (`code_version`: package version, git commit, whether
    the checkout differed from it); a resume under other code adds that to ``provenance["code_resumed"]``."""
    code = code_version()
    if not resuming:
        provenance["code"] = code
    elif code != provenance.get("code") and code not in provenance.get("code_resumed", []):
        provenance.setdefault("code_resumed", []).append(code)


def check_val_camera(val_data: list[str], data: list[str]) -> None:
    """Warn when the validation folders were recorded through another camera than the training data."""
    val_camera, val_cameras = data_camera(val_data)
    camera, cameras = data_camera(data)
    if val_cameras and cameras and (val_camera is None or val_camera != camera):
        print(f"warning: the --val-data folders were recorded through another camera ({val_cameras}) than the "
              f"--data folders ({cameras}): the validation losses measure a change of camera too",
              file=sys.stderr)  # fmt: skip


DECODER_FILE = "mae_decoder.safetensors"  # a pre-training run's decoder, beside its checkpoint


def check_run_kind(directory: Path, kind: str) -> None:
    """Refuse to resume, as a `kind` run ("train" or "pretrain"), the saved run in `directory` (``OUT/last``) that the
    other command made; runs saved before the kind was recorded are told apart by the pre-trainer's decoder file."""
    state = json.loads((directory / "trainer_state.json").read_text())
    found = state.get("run") or ("pretrain" if (directory / DECODER_FILE).is_file() else "train")
    if found == kind:
        return
    out = directory.parent
    if found == "pretrain":
        raise ConfigError(
            f"cannot resume: {out} holds a `pignav pretrain` run, not a `pignav train` one; continue it with the "
            f"`pignav pretrain` command that started it plus --resume, or fine-tune from it in a new folder: `pignav "
            f"train --init {directory} --out NEW_DIR ...`"
        )
    raise ConfigError(
        f"cannot resume: {out} holds a `pignav train` run, not a `pignav pretrain` one; continue it with the `pignav "
        f"train` command that started it plus --resume, or pre-train in a new --out (`--init {directory}` starts "
        "from its weights)"
    )


def check_data_spacing(data: NavDataset, spacing: float, given: bool = False) -> None:
    """Warn (stderr) where the training frames' spacing is not the model's: labels are learned in units of each
    dataset's own spacing and come out of the model in units of ``spacing``, so a model of 0.25 m trained on frames
    0.5 m apart would drive half the distances it should unless that is meant (`given`: --spacing was passed)."""
    found = sorted({t.spacing for t in data.trajectories})
    if given or found == [spacing]:
        return
    print(f"warning: the --data frames are {', '.join(f'{s:g}' for s in found)} m apart but the model outputs units "
          f"of {spacing:g} m (its metric_waypoint_spacing): its waypoints and distances will be scaled by that "
          f"spacing at inference. Pass --spacing with the frame spacing of the robot it will drive to confirm or "
          "change it", file=sys.stderr)  # fmt: skip


def restore_run_state(run: Any, directory: Path) -> None:
    """Load a saved run's optimizer state (``optimizer.pt``, tensors only) into ``run.optimizer`` and its step, wall
    time and validation history (``trainer_state.json``) into ``run``; for `Trainer` and the pre-trainer alike."""
    state = json.loads((directory / "trainer_state.json").read_text())
    opt = torch.load(directory / "optimizer.pt", map_location=run.device, weights_only=True)
    run.optimizer.load_state_dict(opt)
    run.global_step = int(state["global_step"])
    run.wall_time_s = float(state.get("wall_time_s", 0.0))
    run.history = state.get("history", [])


# what a resumed `pignav train` run must keep: its loss, its samples, its schedule and its validation set.
# --max-steps, --save-every, --threads, --bf16 and the --data folders' paths may change (--val-data's may be written
# otherwise but must name the same folders), and --epochs, which re-plans
# the cosine decay from the step the run stopped at (the data's sample count is checked apart: Trainer.__init__)
RESUME_KEEPS = ("batch_size", "lr", "weight_decay", "warmup_steps", "clip_grad", "seed", "val_fraction",
                "max_goal_frames", "augment", "max_crop", "flip_prob", "negative_prob", "negative_min_distance",
                "negative_max_distance", "loss_weights", "waypoint_weights", "pose_weights", "steps_per_epoch",
                "val_data", "backward_prob", "cross_prob")
RESUME_ABSENT = {"val_data": None, "backward_prob": 0.0, "cross_prob": 0.0}  # what a saved run without the key ran with


def _resolved(roots: list[str] | None) -> list[tuple[Path, float | None]] | None:
    """Data folders as (absolute folder, spacing): relative paths are taken from the working directory."""
    return None if roots is None else [(p.resolve(), sp) for p, sp in map(parse_root, roots)]


def check_resumed_options(directory: Path, config: TrainConfig) -> None:
    """Refuse to resume the run saved in `directory` (``OUT/last``) with options that change its loss, its samples
    or its schedule (a resumed run would silently train something else from the step it stopped at)."""
    saved = json.loads((directory / "config.json").read_text()).get("provenance", {}).get("train_config", {})
    saved = {**RESUME_ABSENT, **saved}  # a run saved before an option existed ran as if it were unset
    now = json.loads(json.dumps(asdict(config)))  # the form the saved options took (lists, str keys)
    same = {"val_data": lambda a, b: _resolved(a) == _resolved(b)}
    changed = [k for k in RESUME_KEEPS if k in saved and not same.get(k, operator.eq)(saved[k], now[k])]
    if changed:
        raise ConfigError(
            f"--resume: {directory} was trained with "
            + ", ".join(_option_text(k, saved[k]) + f" (now {_option_text(k, now[k])})" for k in changed)
            + "; a resumed run keeps them (--max-steps, --save-every, --threads, --bf16, the --data paths and "
            f"--epochs may change): give the command that started it plus --resume, or fine-tune from it in a new "
            f"folder (--init {directory} --out NEW_DIR)"
        )


def _option_text(name: str, value: Any) -> str:
    """An option as `pignav train` takes it: ``--lr 0.0003``, ``--pose-weights 1,2,25,25``, ``--no-augment``."""
    if name == "augment":
        return "augmentation on" if value else "--no-augment"
    flag = "--" + name.replace("_", "-")
    if value is None or value == {}:
        return f"{flag} unset"
    if name == "val_data":
        return " ".join(f"{flag} {shlex.quote(v)}" for v in value)
    if isinstance(value, dict):
        return f"{flag} '" + json.dumps(value, separators=(",", ":")) + "'"
    if isinstance(value, list):
        return f"{flag} " + ",".join(_number_text(v) for v in value)
    return f"{flag} {value}"


def _number_text(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else repr(float(v))


def held_out(roots: list[str], **kwargs) -> NavDataset | None:
    """The validation split of `roots` (`NavDataset` options in `kwargs`); None where no share is held out or the
    datasets have too few trajectories to hold any out."""
    if kwargs.get("val_fraction", 0) <= 0:
        return None
    try:
        return NavDataset(roots, split="val", **kwargs)
    except Exception as exc:
        if "no trajectories" not in str(exc):
            raise
        return None


def adamw(model: torch.nn.Module, lr: float, weight_decay: float) -> torch.optim.AdamW:
    """AdamW with weight decay on every parameter of 2 or more dimensions whose name does not contain "embed" (so not on
    biases, norms, or the embeddings and layers named so); as the bundled checkpoints were trained."""
    params = list(model.named_parameters())
    decayed = {n for n, p in params if p.ndim >= 2 and "embed" not in n}
    groups = [{"params": [p for n, p in params if n in decayed], "weight_decay": weight_decay},
              {"params": [p for n, p in params if n not in decayed], "weight_decay": 0.0}]  # fmt: skip
    return torch.optim.AdamW(groups, lr=lr, betas=(0.9, 0.95))


def attention_backend(device: torch.device):
    """The SDPA kernel to train with: on CPU the math kernel trains ~25% faster than the default fused one (its
    backward is slow)."""
    if device.type == "cpu":
        return sdpa_kernel(SDPBackend.MATH)
    return contextlib.nullcontext()


def replace_dir(tmp: Path, directory: Path) -> Path:
    """Move the fully written folder `tmp` to `directory`, replacing what was there, so a kill at any moment
    leaves either the old or the new checkpoint whole."""
    old = directory.with_name(directory.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if directory.exists():
        os.replace(directory, old)
    os.replace(tmp, directory)
    shutil.rmtree(old, ignore_errors=True)
    return directory


class Trainer:
    """Trains a `PigNavModel` on GNM-layout datasets. `run()` returns the final checkpoint directory."""

    def __init__(self, config: TrainConfig, model_config: PigNavConfig | None = None, *, progress: bool = True):
        self.cfg = config
        self.out = Path(config.out)
        self.progress = progress
        if config.threads:
            torch.set_num_threads(config.threads)
        self.device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
        resume_dir = self.out / "last"
        self.resuming = (resume_dir / "trainer_state.json").is_file()
        torch.manual_seed(config.seed)
        if self.resuming:
            check_run_kind(resume_dir, "train")
            self.model, self.provenance = build_model(None, str(resume_dir))
            K = self.model.config.context_frames
            if config.context_frames is not None and config.context_frames != K:
                raise ConfigError(
                    f"{resume_dir} takes {K} context frames; a resumed run keeps them (asked for "
                    f"{config.context_frames}: leave --context-frames out, or give {K})"
                )
            had_embed = self.model.config.goal_embed
            if config.goal_embed is not None and config.goal_embed != had_embed:
                raise ConfigError(f"{resume_dir} has the {had_embed!r} goal embedding; a resumed run keeps it (asked "
                                  f"for {config.goal_embed!r}: leave --goal-embed out, or start a new run with "
                                  f"--init {resume_dir} --goal-embed {config.goal_embed} --out NEW_DIR)")  # fmt: skip
            saved_state = json.loads((resume_dir / "trainer_state.json").read_text())
            self.provenance = saved_state["provenance"]
            check_resumed_options(resume_dir, config)
            had = self.model.config.metric_waypoint_spacing
            if config.spacing is not None and config.spacing != had:
                raise ConfigError(f"{resume_dir} outputs units of {had} m; a resumed run keeps them (asked for "
                                  f"{config.spacing}: leave --spacing out, or give {had})")  # fmt: skip
        else:
            self.model, self.provenance = build_model(model_config, config.init, config.context_frames,
                                                      config.goal_embed)  # fmt: skip
            if config.spacing is not None:
                self.model.config = self.model.config.replace(metric_waypoint_spacing=float(config.spacing))
            record_camera(self.provenance, config.data)
        record_code(self.provenance, resuming=self.resuming)
        self.model.to(self.device)
        mc = self.model.config
        check_waypoint_weights(config.waypoint_weights, mc.num_waypoints)  # before minutes of decoding
        check_loss_weights(config.loss_weights, mc.heads)
        self.train_set = NavDataset(
            config.data, image_size=mc.image_size, preprocess=mc.preprocess, num_waypoints=mc.num_waypoints,
            max_goal_frames=config.max_goal_frames, split="train", val_fraction=config.val_fraction, progress=progress,
            negative_prob=config.negative_prob, negative_min_distance=config.negative_min_distance,
            negative_max_distance=config.negative_max_distance, context_frames=mc.context_frames,
            backward_prob=config.backward_prob, cross_prob=config.cross_prob,
        )  # fmt: skip
        # resumed: the run's spacing was settled (and warned about) when it started
        given = self.resuming or config.spacing is not None
        check_data_spacing(self.train_set, mc.metric_waypoint_spacing, given=given)
        val_options = dict(image_size=mc.image_size, preprocess=mc.preprocess, num_waypoints=mc.num_waypoints,
                           max_goal_frames=config.max_goal_frames, progress=progress,
                           context_frames=mc.context_frames)  # fmt: skip
        if config.val_data:  # a fixed set, the same for every run given it: their validation losses compare
            self.val_set: NavDataset | None = NavDataset(config.val_data, split="all", **val_options)
            check_val_camera(config.val_data, config.data)
        else:
            self.val_set = held_out(config.data, val_fraction=config.val_fraction, **val_options)
        self.optimizer = adamw(self.model, config.lr, config.weight_decay)
        self.bf16 = _use_bf16(config.bf16, self.device)
        self.steps_per_epoch = config.steps_per_epoch or max(1, len(self.train_set) // config.batch_size)
        self.total_steps = self.steps_per_epoch * config.epochs
        self.global_step = 0
        self.wall_time_s = 0.0  # training wall time, summed over resumed sessions
        self.history: list[dict[str, Any]] = []
        if self.resuming:
            restore_run_state(self, resume_dir)
            had_samples = saved_state.get("train_samples")
            if had_samples is not None and had_samples != len(self.train_set):
                raise ConfigError(f"--resume: the --data folders hold {len(self.train_set)} training samples, "
                                  f"{had_samples} when {self.out} started: a resumed run keeps its data; give the "
                                  f"folders it started with, or fine-tune from it in a new folder (--init "
                                  f"{resume_dir} --out NEW_DIR)")  # fmt: skip

    # -- state ----------------------------------------------------------------------------------

    def save(self, directory: Path) -> Path:
        """Write model + optimizer + trainer state to `directory` (via a temp dir, then a rename)."""
        tmp = directory.with_name(directory.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        prov = {**self.provenance, "train_config": asdict(self.cfg), "global_step": self.global_step,
                "wall_time_s": round(self.wall_time_s, 1)}
        save_checkpoint(tmp, self.model.config, self.model.state_dict(), provenance=prov,
                        num_parameters=self.model.num_parameters())  # fmt: skip
        torch.save(self.optimizer.state_dict(), tmp / "optimizer.pt")
        state = {"run": "train", "global_step": self.global_step, "wall_time_s": self.wall_time_s,
                 "train_samples": len(self.train_set),
                 "provenance": self.provenance, "history": self.history}
        (tmp / "trainer_state.json").write_text(json.dumps(state, indent=1))
        return replace_dir(tmp, directory)

    # -- loop -----------------------------------------------------------------------------------

    def _autocast(self):
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.bf16)


    def train_step(self, batch) -> dict[str, float]:
        self.model.train()
        batch = batch.to(self.device)
        for group in self.optimizer.param_groups:
            group["lr"] = self.cfg.lr * _lr_factor(self.global_step, self.cfg.warmup_steps, self.total_steps)
        with attention_backend(self.device):
            with self._autocast():
                pred = self.model(batch.obs, batch.goal, batch.context)
            pred = {k: v.float() for k, v in pred.items()}
            loss, terms = pignav_loss(pred, batch.targets, self.cfg.loss_weights, self.cfg.waypoint_weights,
                                      self.cfg.pose_weights)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.clip_grad)
        self.optimizer.step()
        self.global_step += 1
        return {"loss": float(loss.detach()), **terms, "grad_norm": float(grad_norm)}

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        """Mean loss terms on a fixed set of held-out (obs, goal) pairs, plus metric errors, plus
        ``val_loss_mean_target``: the loss of one constant prediction, the mean of those pairs' targets (what a model
        that ignores its images can do best; a model near it has learned almost nothing from them)."""
        if self.val_set is None:
            return {}
        self.model.eval()
        rng = np.random.default_rng([self.cfg.seed, 999])
        n = min(self.cfg.val_samples, len(self.val_set))
        order = rng.permutation(len(self.val_set))[:n]
        sums: dict[str, float] = {}
        all_targets: list[dict[str, torch.Tensor]] = []
        for start in range(0, n, self.cfg.batch_size):
            idx = order[start : start + self.cfg.batch_size]
            batch = self.val_set.batch(idx, rng).to(self.device)
            all_targets.append(batch.targets)
            with self._autocast():
                pred = self.model(batch.obs, batch.goal, batch.context)
            pred = {k: v.float() for k, v in pred.items()}
            loss, terms = pignav_loss(pred, batch.targets, self.cfg.loss_weights, self.cfg.waypoint_weights,
                                      self.cfg.pose_weights)
            # metres: each sample's targets are in units of its own dataset's spacing
            spacing = batch.spacing if batch.spacing is not None else self.model.config.metric_waypoint_spacing
            wp1_err = (pred["waypoints"][:, 0, :2] - batch.targets["waypoints"][:, 0, :2]).norm(dim=-1)
            extra = {"wp1_err_m": float((wp1_err * spacing).mean())}
            if "distance" in pred:
                extra["dist_err_m"] = float(((pred["distance"] - batch.targets["distance"]).abs() * spacing).mean())
            for k, v in {"loss": float(loss), **terms, **extra}.items():
                sums[k] = sums.get(k, 0.0) + v * len(idx)
        out = {f"val_{k}": v / n for k, v in sums.items()}
        targets = {k: torch.cat([t[k] for t in all_targets]) for k in all_targets[0]}
        positive = targets["negative"] < 0.5 if "negative" in targets else torch.ones(n, dtype=torch.bool)
        if not positive.any():  # every held-out sample a look-alike negative: the mean over all of them
            positive = ~positive
        constant = {k: v[positive].float().mean(0, keepdim=True).expand_as(v)
                    for k, v in targets.items() if k in pred}  # fmt: skip
        total, terms = pignav_loss(constant, targets, self.cfg.loss_weights, self.cfg.waypoint_weights,
                                   self.cfg.pose_weights)
        out["val_loss_mean_target"] = float(total)
        out.update({f"val_{k}_mean_target": v for k, v in terms.items()})  # each head's term: which ones learn
        return out

    def run(self) -> Path:
        cfg = self.cfg
        self.out.mkdir(parents=True, exist_ok=True)
        log = (self.out / "log.jsonl").open("a")
        from tqdm.auto import tqdm

        start_step = self.global_step
        last_steps = min(self.total_steps, cfg.max_steps) if cfg.max_steps else self.total_steps
        bar = tqdm(total=last_steps, initial=start_step, desc="training", disable=not self.progress, unit="step")
        if self.progress and start_step < last_steps:
            auto_off = not self.bf16 and cfg.bf16 == "auto" and self.device.type == "cpu"
            why = " (auto: this CPU has no AMX or AVX512-BF16)" if auto_off else ""
            bar.write(f"training on {self.device}, bfloat16 autocast {'on' if self.bf16 else 'off'}{why}, "
                      f"{torch.get_num_threads()} threads")
        t0, seen = time.perf_counter(), 0
        wall0 = self.wall_time_s
        try:
            while self.global_step < last_steps:
                epoch, b = divmod(self.global_step, self.steps_per_epoch)
                order = np.random.default_rng([cfg.seed, epoch]).permutation(len(self.train_set))
                per_pass = len(order) // cfg.batch_size or 1
                k = b % per_pass
                idx = order[k * cfg.batch_size : (k + 1) * cfg.batch_size]
                rng = np.random.default_rng([cfg.seed, epoch, b])
                batch = self.train_set.batch(idx, rng, augment=cfg.augment, flip_prob=cfg.flip_prob,
                                             max_crop=cfg.max_crop)
                stats = self.train_step(batch)
                seen += len(idx)
                elapsed = time.perf_counter() - t0
                self.wall_time_s = wall0 + elapsed
                rate = seen / elapsed
                bar.update(1)
                bar.set_postfix(loss=f"{stats['loss']:.3f}", samples_s=f"{rate:.0f}", epoch=epoch)
                if self.global_step % cfg.log_every == 0:
                    row = {"step": self.global_step, "epoch": epoch, "samples_per_s": rate,
                           "wall_time_s": round(self.wall_time_s, 1), **stats}
                    log.write(json.dumps(row) + "\n")
                    log.flush()
                if self.global_step % self.steps_per_epoch == 0:
                    val = self.validate()
                    row = {"step": self.global_step, "epoch": epoch + 1, "wall_time_s": round(self.wall_time_s, 1),
                           **val}
                    self.history.append(row)
                    log.write(json.dumps(row) + "\n")
                    log.flush()
                    if val:
                        bar.write(" ".join(f"{k}={v:.4f}" for k, v in row.items()))
                    self.save(self.out / f"epoch_{epoch + 1:03d}")
                    self.save(self.out / "last")
                elif self.global_step % cfg.save_every == 0:
                    self.save(self.out / "last")
        finally:
            bar.close()
            log.close()
        if self.global_step > start_step and self.global_step % self.steps_per_epoch != 0:
            self.save(self.out / "last")
        return self.out / "last"


def train(config: TrainConfig, model_config: PigNavConfig | None = None, *, progress: bool = True) -> Path:
    """Train (or resume, if ``OUT/last`` holds a trainer state) and return the final checkpoint dir."""
    return Trainer(config, model_config, progress=progress).run()
