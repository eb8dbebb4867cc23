"""Masked-image pre-training of the PIG-Nav encoder on a dataset's own frames (`pignav pretrain`).

The paper starts its encoder from MAE weights (He et al., 2022): a ViT taught to fill in hidden patches of an
image before it ever sees a navigation label. No such weights exist for this project's small sizes and
low-resolution renders, so this module trains them, on the frames of any GNM-layout dataset (no navigation labels are
learnt; the trajectories' poses only split them where the robot jumped, as in training, and pair frames of one
trajectory). Two modes:

* ``pair_gap = 0``, **MAE** (the paper's): one frame; ``mask_ratio`` of its patches are hidden, the encoder sees
  the CLS token and the visible patches only, and a small decoder rebuilds the hidden ones.
* ``pair_gap = G > 0``, **cross-view**: two different frames of one trajectory at most G frames apart, one in the
  observation's place and one in the goal's, in one early-fusion encoder pass (as `PigNavModel` sees an
  (observation, goal) pair). One of them (drawn per sample) has ``mask_ratio`` of its patches replaced by a
  learnable mask token; the other is whole. The decoder reads the encoder's outputs at the masked image's
  positions only, so whatever the whole image tells about the hidden patches must cross between the images
  *inside the encoder*: the matching of two views an image-goal policy needs. Validation reports the loss
  with each sample's whole image swapped for another sample's (``val_loss_other_view``): the gap to
  ``val_loss`` is how much the encoder uses the second view.

The loss is MAE's: mean squared error on the hidden patches only, each target patch normalised by its own mean
and variance (``norm_pix_loss``).

Output (`OUT`)::

    OUT/last/              config.json + model.safetensors: a save_pretrained checkpoint of the whole PigNavModel
                           (encoder pretrained; the heads not trained: random, or the --init's), so that
                           `pignav train --init OUT/last` starts from it; beside it mae_decoder.safetensors,
                           optimizer.pt and trainer_state.json (for --resume)
    OUT/log.jsonl          one JSON line per logged step and per validation
    OUT/reconstructions.png   validation frames: (other view,) original, masked, rebuilt; at each validation

Batches, masks and augmentation are a pure function of (seed, step), so a resumed run continues exactly.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from safetensors.torch import load_file, save_file
from torch import nn

from ..checkpoint import save_checkpoint
from ..config import PigNavConfig
from ..errors import ConfigError
from ..modeling.pignav import PigNavModel
from ..modeling.vit import Block
from ..preprocess import preprocess_images
from .dataset import NavDataset, augment_images
from .trainer import (
    DECODER_FILE,
    _lr_factor,
    _use_bf16,
    adamw,
    attention_backend,
    build_model,
    check_run_kind,
    held_out,
    record_camera,
    record_code,
    replace_dir,
    restore_run_state,
)


@dataclass
class PretrainConfig:
    """Options of a pre-training run (serialised into the checkpoints' provenance)."""

    data: list[str]
    out: str
    steps: int = 2000
    batch_size: int = 128
    mask_ratio: float | None = None  # share of the masked image's patches hidden (None: 0.75 MAE, 0.9 cross-view)
    pair_gap: int = 0  # 0: MAE on single frames; G > 0: cross-view pairs at most G frames apart
    decoder_width: int = 128
    decoder_depth: int = 2
    decoder_heads: int = 4
    lr: float = 1e-3
    weight_decay: float = 0.05
    warmup_steps: int = 100
    clip_grad: float = 1.0
    bf16: str = "auto"  # "auto" | "on" | "off"
    seed: int = 0
    val_fraction: float = 0.05
    val_samples: int = 256
    augment: bool = True
    max_crop: float = 0.1
    save_every: int = 200
    val_every: int = 500
    log_every: int = 20
    init: str | None = None  # a checkpoint name / directory to continue from (default: random)
    threads: int | None = None

    def __post_init__(self) -> None:
        if not self.data:
            raise ConfigError("data: give at least one dataset folder")
        for name in ("steps", "batch_size", "decoder_width", "decoder_depth", "decoder_heads", "save_every",
                     "val_every", "log_every", "val_samples"):  # fmt: skip
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.decoder_width % self.decoder_heads:
            raise ConfigError(
                f"decoder_width ({self.decoder_width}) must be a multiple of decoder_heads ({self.decoder_heads})"
            )
        if self.pair_gap < 0:
            raise ConfigError(f"pair_gap must be >= 0 frames (0: single-frame MAE), got {self.pair_gap}")
        if self.mask_ratio is None:
            self.mask_ratio = 0.9 if self.pair_gap else 0.75
        if not 0 < self.mask_ratio < 1:
            raise ConfigError(f"mask_ratio must be in (0, 1), got {self.mask_ratio}")
        if self.bf16 not in ("auto", "on", "off"):
            raise ConfigError(f"bf16 must be 'auto', 'on' or 'off', got {self.bf16!r}")
        if not 0 <= self.max_crop < 0.5:
            raise ConfigError(f"max_crop must be in [0, 0.5), got {self.max_crop}")
        if not 0 <= self.val_fraction < 1:
            raise ConfigError(f"val_fraction must be in [0, 1), got {self.val_fraction}")


def patchify(images: torch.Tensor, patch_size: int) -> torch.Tensor:
    """(B, 3, S, S) -> (B, N, p*p*3), patches row-major over the grid (as `PatchEmbed` orders its tokens)."""
    B, C, S, _ = images.shape
    g = S // patch_size
    x = images.reshape(B, C, g, patch_size, g, patch_size)
    return x.permute(0, 2, 4, 3, 5, 1).reshape(B, g * g, patch_size * patch_size * C)


def unpatchify(patches: torch.Tensor, patch_size: int) -> torch.Tensor:
    """The inverse of `patchify`: (B, N, p*p*3) -> (B, 3, S, S)."""
    B, N, _ = patches.shape
    g = math.isqrt(N)
    x = patches.reshape(B, g, g, patch_size, patch_size, 3)
    return x.permute(0, 5, 1, 3, 2, 4).reshape(B, 3, g * patch_size, g * patch_size)


def random_masks(batch: int, num_patches: int, mask_ratio: float, generator: torch.Generator) -> torch.Tensor:
    """(B, N) bool, True where a patch is hidden; exactly round(N * mask_ratio) per row (at least one kept)."""
    hidden = min(num_patches - 1, max(1, int(round(num_patches * mask_ratio))))
    order = torch.rand(batch, num_patches, generator=generator).argsort(dim=1)
    return order.argsort(dim=1) < hidden  # the first `hidden` of a random order


def pick_partners(t: np.ndarray, lengths: np.ndarray, gap: int, rng: np.random.Generator) -> np.ndarray:
    """For frames `t` of trajectories of `lengths` (>= 2) frames: a partner frame per sample, uniform over the frames at
    most `gap` away in the same trajectory, never the frame itself."""
    lo, hi = np.maximum(0, t - gap), np.minimum(lengths - 1, t + gap)
    partner = lo + (rng.uniform(size=len(t)) * (hi - lo)).astype(np.int64)  # one of the hi - lo frames other than t
    return partner + (partner >= t)


class MaskedImageModel(nn.Module):
    """A `PigNavModel`'s encoder with a small MAE decoder for pre-training (the heads are not used).

    forward(target, mask, target_type, other=None) -> (B, N, p*p*3) predicted patches of `target`, in units of
    each target patch's own normalisation. `target_type` (B,) says which place (0 = observation, 1 = goal)
    the masked image takes; `other` (cross-view) is the whole image in the other place.
    """

    def __init__(self, encoder: PigNavModel, width: int = 128, depth: int = 2, heads: int = 4) -> None:
        super().__init__()
        self.encoder = encoder
        c = encoder.config
        C, N = c.width, c.num_patches
        self.mask_token = nn.Parameter(torch.zeros(1, 1, C))  # cross-view: a hidden patch in the encoder's input
        self.decoder_embed = nn.Linear(C, width)
        self.decoder_mask_token = nn.Parameter(torch.zeros(1, 1, width))
        self.decoder_pos_embed = nn.Parameter(torch.zeros(1, 1 + N, width))
        self.decoder_blocks = nn.ModuleList(Block(width, heads, 4.0, None) for _ in range(depth))
        self.decoder_norm = nn.LayerNorm(width, eps=1e-6)
        self.decoder_pred = nn.Linear(width, c.patch_size**2 * 3)
        for p in (self.mask_token, self.decoder_mask_token, self.decoder_pos_embed):
            nn.init.trunc_normal_(p, std=0.02)
        for name, m in self.named_modules():
            if name.startswith("decoder") and isinstance(m, nn.Linear):
                nn.init.trunc_normal_(m.weight, std=0.02)
                nn.init.zeros_(m.bias)

    def decoder_state_dict(self) -> dict[str, torch.Tensor]:
        return {k: v for k, v in self.state_dict().items() if not k.startswith("encoder.")}

    def forward(
        self, target: torch.Tensor, mask: torch.Tensor, target_type: torch.Tensor, other: torch.Tensor | None = None
    ) -> torch.Tensor:
        enc = self.encoder
        B, N = mask.shape
        types = enc.type_embed[target_type].unsqueeze(1)  # (B, 1, C)
        x = enc.patch_embed(target)
        cls = (enc.cls_token + enc.pos_embed[:, :1]).expand(B, -1, -1)
        if other is None:  # MAE: the encoder sees the visible patches only
            x = x + enc.pos_embed[:, 1:] + types
            keep = (~mask).nonzero()[:, 1].view(B, -1)  # (B, visible), ascending
            visible = x.gather(1, keep.unsqueeze(-1).expand(-1, -1, x.shape[-1]))
            h = torch.cat([cls, visible], dim=1)
        else:  # cross-view: hidden patches become mask tokens, the other image is whole, one encoder pass
            x = torch.where(mask.unsqueeze(-1), self.mask_token.to(x.dtype), x) + enc.pos_embed[:, 1:] + types
            other_types = enc.type_embed[1 - target_type].unsqueeze(1)
            y = enc.patch_embed(other) + enc.pos_embed[:, 1:] + other_types
            h = torch.cat([cls, x, y], dim=1)
        for block in enc.blocks:
            h = block(h)
        h = self.decoder_embed(enc.norm(h))
        if other is None:  # put the visible tokens back in place, mask tokens elsewhere
            full = self.decoder_mask_token.to(h.dtype).expand(B, N, -1)
            full = full.scatter(1, keep.unsqueeze(-1).expand(-1, -1, h.shape[-1]), h[:, 1:])
        else:  # the masked image's positions only: what the other image says must have crossed in the encoder
            full = h[:, 1 : 1 + N]
        d = torch.cat([h[:, :1], full], dim=1) + self.decoder_pos_embed
        for block in self.decoder_blocks:
            d = block(d)
        return self.decoder_pred(self.decoder_norm(d[:, 1:]))


def masked_patch_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor, patch_size: int) -> torch.Tensor:
    """MAE's loss: mean squared error over the hidden patches, each target patch normalised by its own mean and
    variance. `target` is the (B, 3, S, S) image."""
    patches = patchify(target, patch_size)
    mean, var = patches.mean(-1, keepdim=True), patches.var(-1, keepdim=True)
    per_patch = ((pred - (patches - mean) / (var + 1e-6).sqrt()) ** 2).mean(-1)  # (B, N)
    m = mask.float()
    return (per_patch * m).sum() / m.sum()


@dataclass
class PretrainBatch:
    """Preprocessed images and masks of one step."""

    target: torch.Tensor  # (B, 3, S, S): the masked image
    other: torch.Tensor | None  # (B, 3, S, S): cross-view, the whole one; None for MAE
    mask: torch.Tensor  # (B, N) bool, True where a patch of `target` is hidden
    target_type: torch.Tensor  # (B,) 0: `target` in the observation's place, 1: in the goal's


class Pretrainer:
    """Masked-image pre-training of a `PigNavModel`'s encoder. `run()` returns the final checkpoint directory."""

    def __init__(self, config: PretrainConfig, model_config: PigNavConfig | None = None, *, progress: bool = True):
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
            check_run_kind(resume_dir, "pretrain")
            encoder, _ = build_model(None, str(resume_dir))
            self.provenance = json.loads((resume_dir / "trainer_state.json").read_text())["provenance"]
        else:
            if config.init and Path(config.init).suffix in (".pth", ".pt", ".safetensors", ".bin"):
                raise ConfigError("pretrain --init takes a checkpoint name or directory (a ViT file needs no "
                                  "pre-training: give it to `pignav train --init`)")  # fmt: skip
            encoder, self.provenance = build_model(model_config, config.init)
            record_camera(self.provenance, config.data)
        record_code(self.provenance, resuming=self.resuming)
        c = encoder.config
        if c.num_patches < 2:
            raise ConfigError(
                f"pre-training hides some patches and keeps others: image_size {c.image_size} with patch_size "
                f"{c.patch_size} gives {c.num_patches} patch; use a smaller --patch-size"
            )
        if c.fusion != "early" or c.context_frames or c.goal_embed != "image":
            raise ConfigError(
                f"pre-training needs an early-fusion model without context frames, with the image goal embedding "
                f"(got fusion={c.fusion!r}, context_frames={c.context_frames}, goal_embed={c.goal_embed!r}); "
                "pre-train the early model, then fine-tune with `pignav train --init OUT/last --context-frames K` "
                "or `--goal-embed pair`"
            )
        self.model = MaskedImageModel(encoder, config.decoder_width, config.decoder_depth, config.decoder_heads)
        if self.resuming:
            saved = json.loads((resume_dir / "config.json").read_text())["provenance"].get("pretrain_config", {})
            changed = [k for k in ("pair_gap", "mask_ratio", "decoder_width", "decoder_depth", "decoder_heads",
                                   "batch_size", "seed", "steps") if k in saved and saved[k] != getattr(config, k)]
            if changed and changed != ["steps"]:
                raise ConfigError(
                    f"--resume: {resume_dir} was pre-trained with "
                    + ", ".join(f"{k}={saved[k]!r}" for k in changed if k != "steps")
                    + "; a resumed run keeps them (only --steps may change): give the same options, or a new --out"
                )
            result = self.model.load_state_dict(load_file(str(resume_dir / DECODER_FILE)), strict=False)
            missing = [k for k in result.missing_keys if not k.startswith("encoder.")]
            if missing or result.unexpected_keys:
                raise ConfigError(f"--resume: {resume_dir / DECODER_FILE} does not fit this decoder (missing "
                                  f"{missing[:4]}, unexpected {result.unexpected_keys[:4]})")  # fmt: skip
        self.model.to(self.device)
        kwargs = dict(image_size=c.image_size, preprocess=c.preprocess, num_waypoints=c.num_waypoints,
                      val_fraction=config.val_fraction, progress=progress)  # fmt: skip
        self.train_set = NavDataset(config.data, split="train", **kwargs)
        self.val_set = held_out(config.data, **kwargs)
        self.optimizer = adamw(self.model, config.lr, config.weight_decay)
        self.bf16 = _use_bf16(config.bf16, self.device)
        self.global_step = 0
        self.wall_time_s = 0.0
        self.history: list[dict[str, Any]] = []
        if self.resuming:
            restore_run_state(self, resume_dir)

    # -- batches --------------------------------------------------------------------------------

    def make_batch(self, dataset: NavDataset, rng: np.random.Generator, n: int, augment: bool) -> PretrainBatch:
        """`n` samples drawn from `rng` (frames; cross-view: a frame and a partner at most pair_gap away)."""
        cfg, c = self.cfg, self.model.encoder.config
        pool = dataset.index if not cfg.pair_gap else self._pair_pool(dataset)
        rows = pool[rng.integers(0, len(pool), size=n)]
        first = dataset.offsets[rows[:, 0]] + rows[:, 1]
        target_type = rng.integers(0, 2, size=n)
        masks = random_masks(n, c.num_patches, cfg.mask_ratio, torch.Generator().manual_seed(int(rng.integers(2**62))))
        images = [dataset.frames[first]]
        if cfg.pair_gap:
            partner = pick_partners(rows[:, 1], self._lengths(dataset)[rows[:, 0]], cfg.pair_gap, rng)
            images.append(dataset.frames[dataset.offsets[rows[:, 0]] + partner])
        tensors = []
        for arr in images:  # each image its own crop and jitter
            arr = augment_images(arr, rng, cfg.max_crop) if augment else np.ascontiguousarray(arr)
            tensors.append(preprocess_images(arr, c.image_size, c.preprocess)[0])
        other = tensors[1] if cfg.pair_gap else None
        return PretrainBatch(tensors[0], other, masks, torch.from_numpy(target_type))

    @staticmethod
    def _lengths(dataset: NavDataset) -> np.ndarray:
        return np.array([len(t) for t in dataset.trajectories])

    def _pair_pool(self, dataset: NavDataset) -> np.ndarray:
        """The sample rows whose trajectory has a second frame to pair them with."""
        keep = self._lengths(dataset)[dataset.index[:, 0]] >= 2
        if not keep.any():
            raise ConfigError("--pair-gap needs trajectories of at least 2 frames; these datasets have none")
        return dataset.index[keep]

    # -- steps ----------------------------------------------------------------------------------

    def _loss(self, batch: PretrainBatch, other: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        dev = self.device
        target, mask, types = batch.target.to(dev), batch.mask.to(dev), batch.target_type.to(dev)
        with torch.autocast(dev.type, dtype=torch.bfloat16, enabled=self.bf16):
            pred = self.model(target, mask, types, None if other is None else other.to(dev))
        pred = pred.float()
        return masked_patch_loss(pred, target, mask, self.model.encoder.config.patch_size), pred

    def train_step(self, batch: PretrainBatch) -> dict[str, float]:
        self.model.train()
        for group in self.optimizer.param_groups:
            group["lr"] = self.cfg.lr * _lr_factor(self.global_step, self.cfg.warmup_steps, self.cfg.steps)
        with attention_backend(self.device):
            loss, _ = self._loss(batch, batch.other)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.clip_grad)
        self.optimizer.step()
        self.global_step += 1
        return {"loss": float(loss.detach()), "grad_norm": float(grad_norm)}

    def _val_batches(self):
        rng = np.random.default_rng([self.cfg.seed, 999])
        n, bs = self.cfg.val_samples, self.cfg.batch_size
        return [self.make_batch(self.val_set, rng, min(bs, n - s), augment=False) for s in range(0, n, bs)]

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        """Mean masked-patch loss on fixed held-out samples and masks (cross-view: also with another sample's
        whole image, `val_loss_other_view`)."""
        if self.val_set is None:
            return {}
        self.model.eval()
        sums, counts = {"val_loss": 0.0, "val_loss_other_view": 0.0}, {"val_loss": 0, "val_loss_other_view": 0}
        batches = self._val_batches()
        for batch in batches:
            sums["val_loss"] += float(self._loss(batch, batch.other)[0]) * len(batch.mask)
            counts["val_loss"] += len(batch.mask)
            if batch.other is not None and len(batch.mask) > 1:
                shifted = batch.other.roll(1, dims=0)  # another sample's view: no help with this one
                sums["val_loss_other_view"] += float(self._loss(batch, shifted)[0]) * len(batch.mask)
                counts["val_loss_other_view"] += len(batch.mask)
        out = {k: sums[k] / counts[k] for k in sums if counts[k]}
        self.save_reconstructions(batches[0])
        return out

    @torch.no_grad()
    def save_reconstructions(self, batch: PretrainBatch, count: int = 6) -> Path:
        """OUT/reconstructions.png: per row (the whole other view,) the original, its masked input and the
        rebuilt image (hidden patches from the decoder, shown with the original patch's mean and variance, as
        MAE's own figures do; visible patches as they were)."""
        c = self.model.encoder.config
        p, k = c.patch_size, min(count, len(batch.mask))
        sub = PretrainBatch(batch.target[:k], None if batch.other is None else batch.other[:k], batch.mask[:k],
                            batch.target_type[:k])  # fmt: skip
        _, pred = self._loss(sub, sub.other)
        patches = patchify(sub.target, p)
        mean, std = patches.mean(-1, keepdim=True), (patches.var(-1, keepdim=True) + 1e-6).sqrt()
        hidden = sub.mask.unsqueeze(-1).cpu()
        rebuilt = unpatchify(torch.where(hidden, pred.cpu() * std + mean, patches), p)
        masked = unpatchify(torch.where(hidden, torch.zeros_like(patches), patches), p)
        mean_rgb = torch.tensor(c.preprocess.mean).view(1, 3, 1, 1)
        std_rgb = torch.tensor(c.preprocess.std).view(1, 3, 1, 1)
        columns = ([sub.other] if sub.other is not None else []) + [sub.target, masked, rebuilt]
        to_u8 = [((x.cpu() * std_rgb + mean_rgb).clamp(0, 1) * 255).byte().permute(0, 2, 3, 1).numpy() for x in columns]
        grid = np.concatenate([np.concatenate([col[i] for col in to_u8], axis=1) for i in range(k)], axis=0)
        scale = max(1, 256 // c.image_size)
        grid = cv2.resize(grid, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / "reconstructions.png"
        cv2.imwrite(str(path), grid[:, :, ::-1])
        return path

    # -- state ----------------------------------------------------------------------------------

    def save(self, directory: Path) -> Path:
        tmp = directory.with_name(directory.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        init = self.provenance.get("init")
        heads = ("untrained (random initialisation): fine-tune with `pignav train --init` before use"
                 if init == "random" else f"as in {init}, not trained here")  # fmt: skip
        prov = {**self.provenance, "pretraining": "cross-view" if self.cfg.pair_gap else "mae", "heads": heads,
                "pretrain_config": asdict(self.cfg), "global_step": self.global_step,
                "wall_time_s": round(self.wall_time_s, 1)}  # fmt: skip
        save_checkpoint(tmp, self.model.encoder.config, self.model.encoder.state_dict(), provenance=prov,
                        num_parameters=self.model.encoder.num_parameters())  # fmt: skip
        save_file({k: v.detach().cpu().contiguous() for k, v in self.model.decoder_state_dict().items()},
                  str(tmp / DECODER_FILE))  # fmt: skip
        torch.save(self.optimizer.state_dict(), tmp / "optimizer.pt")
        state = {"run": "pretrain", "global_step": self.global_step, "wall_time_s": self.wall_time_s,
                 "provenance": self.provenance, "history": self.history}
        (tmp / "trainer_state.json").write_text(json.dumps(state, indent=1))
        replace_dir(tmp, directory)
        return directory

    def run(self) -> Path:
        cfg = self.cfg
        self.out.mkdir(parents=True, exist_ok=True)
        from tqdm.auto import tqdm

        start_step = self.global_step
        bar = tqdm(total=cfg.steps, initial=start_step, desc="pre-training", disable=not self.progress, unit="step")
        if self.progress and start_step < cfg.steps:
            mode = f"cross-view pairs <= {cfg.pair_gap} frames apart" if cfg.pair_gap else "MAE"
            bar.write(f"pre-training ({mode}, {cfg.mask_ratio:.0%} masked) on {self.device}, bfloat16 autocast "
                      f"{'on' if self.bf16 else 'off'}, {torch.get_num_threads()} threads, "
                      f"{len(self.train_set.frames)} training frames")  # fmt: skip
        t0, seen, wall0 = time.perf_counter(), 0, self.wall_time_s
        with (self.out / "log.jsonl").open("a") as log:
            try:
                while self.global_step < cfg.steps:
                    rng = np.random.default_rng([cfg.seed, self.global_step])
                    stats = self.train_step(self.make_batch(self.train_set, rng, cfg.batch_size, cfg.augment))
                    seen += cfg.batch_size
                    elapsed = time.perf_counter() - t0
                    self.wall_time_s = wall0 + elapsed
                    bar.update(1)
                    bar.set_postfix(loss=f"{stats['loss']:.3f}", samples_s=f"{seen / elapsed:.0f}")
                    if self.global_step % cfg.log_every == 0:
                        row = {"step": self.global_step, "samples_per_s": seen / elapsed,
                               "wall_time_s": round(self.wall_time_s, 1), **stats}  # fmt: skip
                        log.write(json.dumps(row) + "\n")
                        log.flush()
                    done = self.global_step == cfg.steps
                    if self.global_step % cfg.val_every == 0 or done:
                        val = self.validate()
                        if val:
                            row = {"step": self.global_step, "wall_time_s": round(self.wall_time_s, 1), **val}
                            self.history.append(row)
                            log.write(json.dumps(row) + "\n")
                            log.flush()
                            bar.write(" ".join(f"{k}={v:.4f}" if isinstance(v, float) else f"{k}={v}"
                                               for k, v in row.items()))  # fmt: skip
                    if self.global_step % cfg.save_every == 0 or done:
                        self.save(self.out / "last")
            finally:
                bar.close()
        return self.out / "last"


def pretrain(config: PretrainConfig, model_config: PigNavConfig | None = None, *, progress: bool = True) -> Path:
    """Pre-train (or resume, if ``OUT/last`` holds a state) and return the checkpoint directory."""
    return Pretrainer(config, model_config, progress=progress).run()


__all__ = ["PretrainConfig", "Pretrainer", "MaskedImageModel", "pretrain", "masked_patch_loss", "patchify",
           "unpatchify", "random_masks"]  # fmt: skip
