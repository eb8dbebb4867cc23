"""Reduced-precision inference copies of a model: bfloat16 weights cast once, or int8 Linear layers.

`Policy` keeps its float32 `PigNavModel` as the source of truth (it is what `save_pretrained` writes and
what training changes) and runs a copy made here when its dtype is ``bfloat16`` or ``int8``:

* ``bfloat16``: every Linear / Conv2d weight and bias is cast to bfloat16 once; the copy runs under
  bfloat16 autocast exactly like the float32 model would (LayerNorm, embeddings and the residual
  stream stay float32). The numbers are the same as autocast on the float32 model, which casts every
  weight again on every call; casting once saves that traffic (about 0.5 GB per ViT-B step).
* ``int8``: dynamic quantization of every Linear layer (weights int8 per output channel, activations
  quantized per call), on oneDNN's AMX / VNNI kernels where the CPU has them. On CPUs with native bfloat16
  the attention (softmax(QK^T)V) and the patch-embedding convolution run in bfloat16, the rest in float32.

`WeightsWatch` tells when the float32 model's weights changed (in-place updates bump a tensor's
version counter), so that the copy can be rebuilt.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Hashable

import torch
from torch import nn

from .errors import ConfigError
from .modeling.vit import Attention

#: Quantized engines in order of preference (oneDNN uses AMX int8 where the CPU has it).
_INT8_ENGINES = ("onednn", "x86", "fbgemm", "qnnpack")


class WeightsWatch:
    """Tells cheaply whether a tensor of `model` was modified in place (version counter) or re-pointed
    (``p.data = ...``) since the watch was made. Submodules added or replaced afterwards are not seen."""

    def __init__(self, model: nn.Module) -> None:
        self._tensors = [*model.parameters(), *model.buffers()]  # collected once: traversal costs ~0.5 ms
        self._key = self._fingerprint()

    def _fingerprint(self) -> Hashable:
        return tuple((t.data_ptr(), t._version) for t in self._tensors)

    def changed(self) -> bool:
        return self._fingerprint() != self._key


class PackedLinear(nn.Module):
    """A bfloat16 Linear whose weight is pre-packed once into oneDNN's blocked (AMX) layout.

    ``forward(x)`` = ``F.linear(x.bfloat16(), weight, bias)``, bit for bit (the same oneDNN kernel), without
    re-laying out the weight on every call (about 25% faster per ViT-B matmul on AMX). With ``gelu=True`` it
    is ``F.gelu(F.linear(...))`` with the (exact, erf) GELU applied to the float32 accumulator before the
    rounding to bfloat16, in the matmul's epilogue (one pass less over the activations). Inference only.
    """

    def __init__(self, linear: nn.Linear, *, gelu: bool = False) -> None:
        super().__init__()
        self.in_features, self.out_features = linear.in_features, linear.out_features
        weight = linear.weight.detach().to(torch.bfloat16)
        self.bias = None if linear.bias is None else linear.bias.detach().to(torch.bfloat16)
        self.packed = torch.ops.mkldnn._reorder_linear_weight(weight, None)
        self.post_op, self.algorithm = ("gelu", "none") if gelu else ("none", "")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x.to(torch.bfloat16)
        return torch.ops.mkldnn._linear_pointwise(x, self.packed, self.bias, self.post_op, [], self.algorithm)


def _is_exact_gelu(module: nn.Module) -> bool:
    return type(module) is nn.GELU and module.approximate == "none"


def _pack_linears(module: nn.Module) -> None:
    """Replace the Linear layers under `module` by `PackedLinear`s, folding a GELU that follows one into it
    (`InFloat32` parts are left alone)."""
    children = list(module.named_children())
    for i, (name, child) in enumerate(children):
        if isinstance(child, InFloat32):
            continue
        if type(child) is not nn.Linear:
            _pack_linears(child)
            continue
        # a GELU right after the Linear: the next child of an nn.Sequential, or `act` after `fc1` (vit.Mlp)
        nxt = children[i + 1] if i + 1 < len(children) else None
        fold = nxt is not None and _is_exact_gelu(nxt[1]) and (isinstance(module, nn.Sequential) or
                                                                (name, nxt[0]) == ("fc1", "act"))  # fmt: skip
        setattr(module, name, PackedLinear(child, gelu=fold))
        if fold:
            setattr(module, nxt[0], nn.Identity())


def _packing_works(device: torch.device) -> bool:
    """Whether `PackedLinear` runs here and matches `F.linear` exactly (CPU with oneDNN bf16 only)."""
    if device.type != "cpu" or not torch.backends.mkldnn.is_available():
        return False
    try:
        if not torch.ops.mkldnn._is_mkldnn_bf16_supported():
            return False
        probe = nn.Linear(64, 48)
        x = torch.randn(2, 5, 64)
        with torch.inference_mode():
            expected = nn.functional.linear(x.bfloat16(), probe.weight.bfloat16(), probe.bias.bfloat16())
            return torch.equal(PackedLinear(probe)(x), expected)
    except (RuntimeError, AttributeError, TypeError):  # an op missing or refused in this torch build
        return False


def bfloat16_copy(model: nn.Module, *, pack: bool = True, heads_in_float32: bool = False) -> nn.Module:
    """A copy of `model` with Linear and Conv2d parameters in bfloat16; run it under bfloat16 autocast.

    With `pack`, where oneDNN supports it, Linear layers become `PackedLinear`s (a following exact GELU folded
    in): faster, and the same numbers as autocast on the float32 model up to the GELU's rounding. With
    ``pack=False`` the copy computes exactly what autocast on the float32 model does.
    `heads_in_float32` keeps the heads float32 (what `Policy` does: see docs/benchmarks.md).
    """
    fast = copy.deepcopy(model)
    device = next(model.parameters()).device
    with torch.no_grad():
        if heads_in_float32:
            _heads_in_float32(fast)
        if pack and _packing_works(device):
            _pack_linears(fast)
        keep = {m for w in fast.modules() if isinstance(w, InFloat32) for m in w.modules()}
        for module in fast.modules():
            if isinstance(module, nn.Linear | nn.Conv2d) and module not in keep:
                module.to(torch.bfloat16)
    for p in fast.parameters():
        p.requires_grad_(False)
    return fast.eval()


class InFloat32(nn.Module):
    """Runs `module` in float32 with autocast off: for the heads, whose one-row matmuls are 3-4x faster in
    float32 than through a bfloat16 / int8 kernel's fixed overhead (and more accurate)."""

    def __init__(self, module: nn.Module) -> None:
        super().__init__()
        self.module = module

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        with torch.autocast(x.device.type, enabled=False):
            return self.module(x.float())


def _heads_in_float32(model: nn.Module) -> None:
    heads = getattr(model, "heads", None)
    if isinstance(heads, nn.ModuleDict):
        for name in list(heads):
            heads[name] = InFloat32(heads[name])


class InBfloat16(nn.Module):
    """Runs `module` (parameters cast to bfloat16) on a bfloat16 copy of its input; returns the input's dtype."""

    def __init__(self, module: nn.Module) -> None:
        super().__init__()
        self.module = module.to(torch.bfloat16)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.module(x.to(torch.bfloat16)).to(x.dtype)


def _bfloat16_is_fast(device: torch.device) -> bool:
    """CPU with native bfloat16 (AVX512-BF16 / AMX), where bf16 attention beats float32."""
    try:
        return device.type == "cpu" and bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (RuntimeError, AttributeError):
        return False


def int8_engine() -> str | None:
    """The quantized engine `int8_copy` uses on this machine, or ``None`` if torch has none."""
    supported = torch.backends.quantized.supported_engines
    return next((e for e in _INT8_ENGINES if e in supported), None)


def int8_copy(model: nn.Module) -> nn.Module:
    """A CPU copy of `model` with the encoder's Linear layers dynamically quantized to int8 (heads float32).

    Weights are quantized per output channel (symmetric), activations per tensor at run time. Where the CPU
    has native bfloat16, attention and the patch embedding run in bfloat16; everything else is float32.
    """
    engine = int8_engine()
    if engine is None:
        raise ConfigError("this torch build has no quantized CPU engine for dtype='int8'; use 'bfloat16' or 'float32'")
    from torch.ao.quantization import per_channel_dynamic_qconfig, quantize_dynamic

    fp32 = copy.deepcopy(model).float().cpu().eval()
    previous = torch.backends.quantized.engine
    torch.backends.quantized.engine = engine  # the engine only matters when the weights are packed
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # torch.ao.quantization's deprecation notice
            # the encoder's Linear layers only: the heads' one-row matmuls are faster (and exact) in float32
            spec = {"blocks" if hasattr(fp32, "blocks") else nn.Linear: per_channel_dynamic_qconfig}
            fast = quantize_dynamic(fp32, spec, dtype=torch.qint8)
    finally:
        torch.backends.quantized.engine = previous
    if _bfloat16_is_fast(next(model.parameters()).device):
        for module in list(fast.modules()):
            if isinstance(module, Attention):
                module.sdpa_dtype = torch.bfloat16
            for name, child in module.named_children():
                if type(child) is nn.Conv2d:
                    setattr(module, name, InBfloat16(child))
    for p in fast.parameters():
        p.requires_grad_(False)
    return fast.eval()
