"""Initialise a PIG-Nav encoder from MAE, timm or DINOv2 ViT weights: one explicit key-mapping filter.

Supported layouts (the real key names of those projects):

* **MAE** (``facebookresearch/mae``, e.g. ``mae_pretrain_vit_base.pth``): ``{"model": {...}}`` with
  timm-style encoder keys plus ``decoder_*`` and ``mask_token``, which are dropped.
* **timm** (``vit_base_patch16_224``): ``cls_token``, ``pos_embed``, ``patch_embed.proj.*``,
  ``blocks.{i}.{norm1,attn.qkv,attn.proj,norm2,mlp.fc1,mlp.fc2}.*``, ``norm.*``; the classifier
  (``head.*``, ``fc_norm.*``, ``pre_logits.*``) and ``reg_token`` are dropped.
* **DINOv2** (``dinov2_vitb14``): as timm plus ``blocks.{i}.ls1.gamma`` / ``ls2.gamma`` (LayerScale:
  set ``PigNavConfig(layer_scale=...)``), ``mask_token`` and ``register_tokens`` (dropped), chunked
  ``blocks.{chunk}.{i}`` keys (flattened), patch 14 (set ``patch_size=14``).

The positional embedding is resampled to the model's patch grid. Files are read with
``torch.load(weights_only=True)`` only, which refuses arbitrary pickled objects.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import torch

from .errors import CheckpointFormatError, CheckpointNotFoundError, ConfigError, StateDictMismatchError
from .modeling.pignav import PigNavModel
from .modeling.vit import resize_pos_embed

FORMATS = ("auto", "mae", "timm", "dinov2")
#: Tensors of MAE's decoder, DINOv2's mask / register tokens and timm's classifier: not part of the encoder.
_DROP_PREFIXES = (
    "decoder", "mask_token", "register_tokens", "reg_token", "dist_token",
    "head.", "head_", "fc_norm.", "pre_logits.", "dino_head.", "ibot_head.",
)  # fmt: skip
_CHUNKED = re.compile(r"^blocks\.(\d+)\.(\d+)\.(.*)$")


@dataclass
class ImportReport:
    """What `load_vit_weights` did: the format it read and where every tensor went."""

    format: str
    loaded: list[str] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)
    resized: list[str] = field(default_factory=list)
    not_from_vit: list[str] = field(default_factory=list)  # model tensors a ViT does not provide


def _read(source: str | os.PathLike | dict) -> dict[str, torch.Tensor]:
    if isinstance(source, dict):
        return source
    path = Path(source)
    if not path.is_file():
        raise CheckpointNotFoundError(f"no ViT weights file at {path}")
    if path.suffix == ".safetensors":
        from safetensors.torch import load_file

        try:
            return load_file(str(path))
        except Exception as exc:  # SafetensorError, OSError
            raise CheckpointFormatError(f"{path} is not a readable safetensors file ({exc})") from None
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises UnpicklingError / RuntimeError subclasses here
        raise CheckpointFormatError(
            f"{path} could not be read with torch.load(weights_only=True) ({type(exc).__name__}: {exc}). "
            "Only plain tensor state dicts are accepted."
        ) from None


def detect_format(state: dict[str, torch.Tensor]) -> str:
    """Guess 'mae', 'timm' or 'dinov2' from the key names."""
    keys = set(state)
    if any(k.startswith("decoder") for k in keys):
        return "mae"
    if any(k.endswith("ls1.gamma") for k in keys) or "mask_token" in keys or "register_tokens" in keys:
        return "dinov2"
    return "timm"


def _unwrap(state: dict) -> dict[str, torch.Tensor]:
    for key in ("model", "state_dict", "teacher"):
        if key in state and isinstance(state[key], dict):
            return _unwrap(state[key])
    return {k.removeprefix("module.").removeprefix("backbone."): v for k, v in state.items()}


def map_vit_state_dict(
    state: dict[str, torch.Tensor], model: PigNavModel, *, format: str = "auto"
) -> tuple[dict[str, torch.Tensor], ImportReport]:
    """Map a foreign ViT state dict onto `model`'s encoder names. Returns (encoder tensors, report).

    Raises `StateDictMismatchError` if any encoder tensor of the model is not provided or has the
    wrong shape (after positional-embedding resampling), naming each one and the likely fix.
    """
    if format not in FORMATS:
        raise ConfigError(f"format must be one of {FORMATS}, got {format!r}")
    state = _unwrap(state)
    fmt = detect_format(state) if format == "auto" else format
    report = ImportReport(fmt)
    mapped: dict[str, torch.Tensor] = {}
    for key, tensor in state.items():
        if not isinstance(tensor, torch.Tensor):
            report.dropped.append(key)
            continue
        if key.startswith(_DROP_PREFIXES):
            report.dropped.append(key)
            continue
        m = _CHUNKED.match(key)
        if m and fmt == "dinov2":
            key = f"blocks.{m.group(2)}.{m.group(3)}"  # BlockChunk: blocks.<chunk>.<i>.x -> blocks.<i>.x
        mapped[key] = tensor.float()

    expected = model.state_dict()
    pe = mapped.get("pos_embed")
    if pe is not None and pe.shape != expected["pos_embed"].shape and pe.ndim == 3:
        try:
            mapped["pos_embed"] = resize_pos_embed(pe, model.config.grid_size)
            report.resized.append("pos_embed")
        except ValueError:
            pass  # not [CLS] + a square grid: reported as mis-shaped below

    wanted = model.encoder_state_keys()
    missing = [k for k in wanted if k not in mapped]
    unexpected = sorted(k for k in mapped if k not in expected or k not in wanted)
    mismatched = [
        f"{k}: {tuple(mapped[k].shape)} in weights, {tuple(expected[k].shape)} in model"
        for k in wanted
        if k in mapped and mapped[k].shape != expected[k].shape
    ]
    if missing or unexpected or mismatched:
        hints = _hints(mapped, expected, missing, unexpected, report.dropped)
        raise StateDictMismatchError(
            f"{fmt} ViT weights do not fit the model: missing {missing[:6]}, unexpected {unexpected[:6]}, "
            f"mis-shaped {mismatched[:6]}. Hint: " + "; ".join(hints),
            missing=missing,
            unexpected=unexpected,
            mismatched=mismatched,
        )
    report.loaded = sorted(mapped)
    report.not_from_vit = [k for k in expected if k not in wanted]
    return {k: mapped[k] for k in wanted}, report


def _hints(
    mapped: dict[str, torch.Tensor],
    expected: dict[str, torch.Tensor],
    missing: list[str],
    unexpected: list[str],
    dropped: list[str],
) -> list[str]:
    """What most likely differs between the weights and the model, and how to fix it."""
    hints = []
    if "norm.weight" in missing and any(k.startswith("fc_norm.") for k in dropped):
        hints.append(
            "these weights come from a global-average-pooling ViT (fc_norm, no final norm); PIG-Nav reads "
            "the CLS token: use a CLS-token checkpoint (MAE pretrain, timm vit_*_patch16_224, DINOv2)"
        )
    if any(".ls1." in k or ".ls2." in k for k in missing + unexpected):
        hints.append(
            "LayerScale tensors (ls1/ls2.gamma) differ: set PigNavConfig(layer_scale=1e-5) for DINOv2 "
            "weights, layer_scale=None for MAE / timm weights"
        )
    w, w_model = mapped.get("patch_embed.proj.weight"), expected["patch_embed.proj.weight"]
    if w is not None and w.ndim == 4:
        if w.shape[0] != w_model.shape[0]:
            hints.append(
                f"width differs: the weights are {w.shape[0]} wide, the model {w_model.shape[0]}; "
                "pick the matching size (tiny=192, small=384, base=768)"
            )
        if w.shape[-1] != w_model.shape[-1]:
            hints.append(
                f"patch size differs: the weights use patch {w.shape[-1]}, the model {w_model.shape[-1]}; "
                "DINOv2 uses patch_size=14, MAE / timm ViT-B/16 patch_size=16"
            )
    depth = {int(k.split(".")[1]) for k in mapped if k.startswith("blocks.") and k.split(".")[1].isdigit()}
    depth_model = {int(k.split(".")[1]) for k in expected if k.startswith("blocks.")}
    if depth and len(depth) != len(depth_model):
        hints.append(f"depth differs: the weights have {len(depth)} blocks, the model {len(depth_model)}")
    if not hints:
        hints.append("check that size / width / depth / num_heads / patch_size match the weights")
    return hints


def load_vit_weights(
    model: PigNavModel, source: str | os.PathLike | dict, *, format: str = "auto"
) -> ImportReport:
    """Copy a MAE / timm / DINOv2 ViT's weights into `model`'s encoder, in place.

    `source` is a ``.pth`` / ``.safetensors`` path or an already-loaded state dict. The image-type
    embedding and the heads keep their initialisation. Returns an `ImportReport`.
    """
    encoder, report = map_vit_state_dict(_read(source), model, format=format)
    result = model.load_state_dict(encoder, strict=False)
    assert not result.unexpected_keys, result.unexpected_keys  # guaranteed by map_vit_state_dict
    return report
