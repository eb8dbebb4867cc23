"""Reduced-precision inference copies of a model: bfloat16 weights cast once, or int8 Linear layers.

`Policy` keeps its float32 `PigNavModel` as the source of truth (it is what `save_pretrained` writes and
what training changes) and runs a copy made here when its dtype is ``bfloat16`` or ``int8``:

* ``bfloat16``: every Linear / Conv2d weight and bias is cast to bfloat16 once; the copy runs under
  bfloat16 autocast exactly like the float32 model would (LayerNorm, embeddings and the residual
  stream stay float32). The numbers are the same as autocast on the float32 model, which casts every
  weight again on every call; casting once saves that traffic (about 0.5 GB per ViT-B step).
* ``int8``: dynamic quantization of every Linear layer (weights int8 per output channel, activations
  quantized per call); the rest runs in float32. On CPUs with AMX / VNNI the oneDNN kernels are used.

`weights_key` tells when the float32 model's weights changed (in-place updates bump a tensor's
version counter), so that the copy can be rebuilt.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Hashable

import torch
from torch import nn

#: Quantized engines in order of preference (oneDNN uses AMX int8 where the CPU has it).
_INT8_ENGINES = ("onednn", "x86", "fbgemm", "qnnpack")


def weights_key(model: nn.Module) -> Hashable:
    """A cheap fingerprint of `model`'s tensors: changes when any is replaced or modified in place."""
    return tuple((t.data_ptr(), t._version) for t in (*model.parameters(), *model.buffers()))


def bfloat16_copy(model: nn.Module) -> nn.Module:
    """A copy of `model` with Linear and Conv2d parameters in bfloat16; run it under bfloat16 autocast."""
    fast = copy.deepcopy(model)
    with torch.no_grad():
        for module in fast.modules():
            if isinstance(module, nn.Linear | nn.Conv2d):
                module.to(torch.bfloat16)
    for p in fast.parameters():
        p.requires_grad_(False)
    return fast.eval()


def int8_engine() -> str | None:
    """The quantized engine `int8_copy` uses on this machine, or ``None`` if torch has none."""
    supported = torch.backends.quantized.supported_engines
    return next((e for e in _INT8_ENGINES if e in supported), None)


def int8_copy(model: nn.Module) -> nn.Module:
    """A float32 copy of `model` with every Linear layer dynamically quantized to int8 (CPU only).

    Weights are quantized per output channel (symmetric), activations per tensor at run time.
    """
    engine = int8_engine()
    if engine is None:
        raise RuntimeError("this torch build has no quantized CPU engine; use dtype='bfloat16' or 'float32'")
    from torch.ao.quantization import per_channel_dynamic_qconfig, quantize_dynamic

    fp32 = copy.deepcopy(model).float().cpu().eval()
    previous = torch.backends.quantized.engine
    torch.backends.quantized.engine = engine  # the engine only matters when the weights are packed
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # torch.ao.quantization's deprecation notice
            fast = quantize_dynamic(fp32, {nn.Linear: per_channel_dynamic_qconfig}, dtype=torch.qint8)
    finally:
        torch.backends.quantized.engine = previous
    for p in fast.parameters():
        p.requires_grad_(False)
    return fast.eval()
