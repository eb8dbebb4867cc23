"""Reduced-precision inference copies of a model: bfloat16 weights cast once, or int8 Linear layers.

`Policy` keeps its float32 `PigNavModel` as the source of truth (it is what `save_pretrained` writes and
what training changes) and runs a copy made here when its dtype is ``bfloat16`` or ``int8``:

* ``bfloat16``: every Linear / Conv2d weight and bias is cast to bfloat16 once; the copy runs under
  bfloat16 autocast exactly like the float32 model would (LayerNorm, embeddings and the residual
  stream stay float32). The numbers are the same as autocast on the float32 model, which casts every
  weight again on every call; casting once saves that traffic (about 0.5 GB per ViT-B step). `Policy`
  keeps the heads and the patch embedding in float32 (`bfloat16_copy`'s options).
* ``int8``: dynamic quantization of the encoder's Linear layers (weights int8 per output channel,
  activations quantized on each call: per tensor for one sample, per sample in a batch). Where torch has
  oneDNN's quantized ops (x86 builds), each transformer block is an `Int8Block`: four `Int8Linear`s (one
  `onednn::qlinear_pointwise` call each, on the AMX / VNNI int8 kernels, with dequantization, bias, a following
  GELU or the residual add in the matmul's epilogue for a single sample) around a three-kernel attention; elsewhere
  torch.ao's ``quantize_dynamic``. On CPUs with native bfloat16 the attention (softmax(QK^T)V) and the patch
  embedding run in bfloat16, the rest in float32.

`WeightsWatch` tells when the float32 model's weights changed (in-place updates bump a tensor's
version counter), so that the copy can be rebuilt.
"""

from __future__ import annotations

import copy
import functools
import warnings
from collections.abc import Hashable, Sequence

import torch
import torch.nn.functional as F
from torch import nn

from .errors import ConfigError
from .modeling.vit import Attention, Block, PatchEmbed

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


class PackedPatchEmbed(nn.Module):
    """`PatchEmbed` as one `PackedLinear` over the image's patches: its convolution has stride = kernel size
    (non-overlapping patches), so it is exactly a matmul of each flattened ``3 x p x p`` patch with the
    kernel; in bfloat16 on AMX this is about three times as fast as oneDNN's bf16 convolution (ViT-B's
    224 px image: 0.22 against 0.67 ms, docs/benchmarks/kernel_probe.py). Returns bfloat16
    (B, N, C) tokens, as the convolution does under bfloat16 autocast. Inference only."""

    def __init__(self, embed: PatchEmbed) -> None:
        super().__init__()
        conv = embed.proj
        self.patch_size = conv.kernel_size[0]
        linear = nn.Linear(conv.weight[0].numel(), conv.out_channels, bias=conv.bias is not None)
        with torch.no_grad():
            linear.weight.copy_(conv.weight.reshape(conv.out_channels, -1))  # (C, 3 * p * p), channel-major
            if conv.bias is not None:
                linear.bias.copy_(conv.bias)
        self.linear = PackedLinear(linear)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear(_flat_patches(x, self.patch_size))


def _flat_patches(x: torch.Tensor, p: int) -> torch.Tensor:
    """(B, c, H, W) images -> (B, N, c * p * p) non-overlapping p x p patches, row-major over the grid, each
    flattened channel-major: the rows a stride-p convolution's kernel (reshaped to (C, c * p * p)) multiplies."""
    B, c, H, W = x.shape
    patches = x.reshape(B, c, H // p, p, W // p, p).permute(0, 2, 4, 1, 3, 5)
    return patches.reshape(B, (H // p) * (W // p), c * p * p)


def _replace_each(module: nn.Module, kind: type, make) -> None:
    """Replace every submodule of exactly type `kind` under `module` by ``make(it)``; `InFloat32` parts are
    left alone."""
    for name, child in module.named_children():
        if type(child) is kind:
            setattr(module, name, make(child))
        elif not isinstance(child, InFloat32):
            _replace_each(child, kind, make)


def _pack_patch_embeds(module: nn.Module) -> None:
    """Replace every `PatchEmbed` under `module` by a `PackedPatchEmbed`."""
    _replace_each(module, PatchEmbed, PackedPatchEmbed)


def _is_exact_gelu(module: nn.Module) -> bool:
    return type(module) is nn.GELU and module.approximate == "none"


def _replace_linears(module: nn.Module, make) -> None:
    """Replace each Linear layer under `module` by ``make(parent, name, linear, gelu)``, folding an exact GELU
    that follows it (the next child of an nn.Sequential, or `act` after `fc1` in vit.Mlp) into the replacement
    (``gelu=True``; the GELU becomes an Identity). `InFloat32` parts are left alone."""
    children = list(module.named_children())
    for i, (name, child) in enumerate(children):
        if isinstance(child, InFloat32):
            continue
        if type(child) is not nn.Linear:
            _replace_linears(child, make)
            continue
        nxt = children[i + 1] if i + 1 < len(children) else None
        fold = nxt is not None and _is_exact_gelu(nxt[1]) and (isinstance(module, nn.Sequential) or
                                                                (name, nxt[0]) == ("fc1", "act"))  # fmt: skip
        setattr(module, name, make(module, name, child, fold))
        if fold:
            setattr(module, nxt[0], nn.Identity())


def _pack_linears(module: nn.Module) -> None:
    """Replace the Linear layers under `module` by `PackedLinear`s (a following GELU folded in)."""
    _replace_linears(module, lambda parent, name, linear, gelu: PackedLinear(linear, gelu=gelu))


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


def bfloat16_copy(
    model: nn.Module,
    *,
    pack: bool = True,
    heads_in_float32: bool = False,
    embed_in_float32: bool = False,
    float32_blocks: Sequence[int] = (),
    float32_blocks_max_batch: int | None = None,
) -> nn.Module:
    """A copy of `model` with Linear and Conv2d parameters in bfloat16; run it under bfloat16 autocast.

    With `pack`, where oneDNN supports it, Linear layers become `PackedLinear`s (a following exact GELU folded
    in) and the patch embedding a `PackedPatchEmbed`: faster, and the same numbers as autocast on the float32
    model up to rounding. With ``pack=False`` the copy computes exactly what autocast on the float32 model does.
    `heads_in_float32` keeps the heads float32 (as one `FusedHeads` where their shapes allow),
    `embed_in_float32` the patch embedding and `float32_blocks` the encoder blocks of those indices, for calls
    of at most `float32_blocks_max_batch` rows if that is set (a `ByBatchSize` holds both versions; larger
    batches run the blocks in bfloat16). `Policy` keeps heads and embedding float32 (the embedding sees the raw
    pixels, whose rounding to bfloat16 is about 40% of the copy's deviation from float32 on the bundled
    checkpoint) and, for small models, block 0 in its single steps (docs/benchmarks.md, "Session 16").
    """
    fast = copy.deepcopy(model)
    _cls_only_last_block(fast)
    device = next(model.parameters()).device
    with torch.no_grad():
        if heads_in_float32:
            _heads_in_float32(fast)
        if float32_blocks:
            _blocks_in_float32(fast, float32_blocks, max_batch=float32_blocks_max_batch)
        if embed_in_float32:
            _embeds_in_float32(fast)
            _motion_in_float32(fast)
            _pair_stem_in_float32(fast)
        if pack and _packing_works(device):
            _pack_patch_embeds(fast)
            _pack_linears(fast)
        keep = {m for w in fast.modules() if isinstance(w, InFloat32) for m in w.modules()}
        for module in fast.modules():
            if isinstance(module, nn.Linear | nn.Conv2d) and module not in keep:
                module.to(torch.bfloat16)
    for p in fast.parameters():
        p.requires_grad_(False)
    return fast.eval()


def _embeds_in_float32(module: nn.Module) -> None:
    """Replace every `PatchEmbed` under `module` by a `Float32PatchEmbed`."""
    _replace_each(module, PatchEmbed, Float32PatchEmbed)


class Float32PatchEmbed(nn.Module):
    """`PatchEmbed` in float32 with autocast off, as a matmul over the image's flattened patches (its
    convolution has stride = kernel size): the same function as the convolution up to float32 summation order,
    and 4% of a bundled checkpoint's bf16 step faster (docs/benchmarks/s16/step_ab.py). Returns float32 (B, N, C)
    tokens. Its weights are plain parameters, not an nn.Linear, so that `bfloat16_copy`'s cast and packing pass
    them by."""

    def __init__(self, embed: PatchEmbed) -> None:
        super().__init__()
        conv = embed.proj
        self.patch_size = conv.kernel_size[0]
        self.weight = nn.Parameter(conv.weight.detach().reshape(conv.out_channels, -1).float().clone(), False)
        self.bias = None if conv.bias is None else nn.Parameter(conv.bias.detach().float().clone(), False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        with torch.autocast(x.device.type, enabled=False):
            return F.linear(_flat_patches(x.float(), self.patch_size), self.weight, self.bias)


def _motion_in_float32(model: nn.Module) -> None:
    """Keep a context model's `motion_embed` float32: its inputs are pixel statistics where "did not move" is
    a difference near zero, which a coarse activation scale would round away (and its matmuls are tiny)."""
    if getattr(model, "motion_embed", None) is not None and not isinstance(model.motion_embed, InFloat32):
        model.motion_embed = InFloat32(model.motion_embed)


def _pair_stem_in_float32(model: nn.Module) -> None:
    """Keep a pair model's goal stem (`PigNavModel.pair_embed`) float32, as the patch embedding is: it too sees the
    raw pixels (of both images)."""
    if getattr(model, "pair_embed", None) is not None and not isinstance(model.pair_embed, InFloat32):
        model.pair_embed = InFloat32(model.pair_embed)


def _cls_only_last_block(model: nn.Module) -> None:
    """Let a `PigNavModel` copy's last block compute the CLS token alone (`PigNavModel.cls_only_last_block`)."""
    if hasattr(model, "cls_only_last_block"):
        model.cls_only_last_block = True


class InFloat32(nn.Module):
    """Runs `module` in float32 with autocast off: for the heads, whose one-row matmuls are 3-4x faster in
    float32 than through a bfloat16 / int8 kernel's fixed overhead (and more accurate). Keyword arguments
    pass through (a `Block`'s ``first_only``)."""

    def __init__(self, module: nn.Module) -> None:
        super().__init__()
        self.module = module

    def forward(self, x: torch.Tensor, **kwargs) -> torch.Tensor:
        with torch.autocast(x.device.type, enabled=False):
            return self.module(x.float(), **kwargs)


def _heads_in_float32(model: nn.Module) -> None:
    """Run `model`'s heads in float32: as one `FusedHeads` where it can (a `PigNavModel`), else each in an
    `InFloat32`."""
    heads = getattr(model, "heads", None)
    if not isinstance(heads, nn.ModuleDict):
        return
    if hasattr(model, "fused_heads") and FusedHeads.fits(heads):
        model.fused_heads = FusedHeads(heads)
    for name in list(heads):  # also what a `FusedHeads` calls `finish` on, which keeps them out of the bf16 cast
        heads[name] = InFloat32(heads[name])


def _blocks_in_float32(model: nn.Module, indices: Sequence[int], *, max_batch: int | None = None) -> None:
    """Wrap `model.blocks[i]` for each i in `indices` in `InFloat32` (with `max_batch`: in a `ByBatchSize`
    that runs it for batches of at most `max_batch` and a copy, left to the bfloat16 cast, for larger ones)."""
    blocks = getattr(model, "blocks", None)
    if not isinstance(blocks, nn.ModuleList):
        raise ConfigError("float32_blocks: this model has no `blocks` list of transformer blocks")
    if max_batch is not None and (isinstance(max_batch, bool) or not isinstance(max_batch, int) or max_batch < 1):
        raise ConfigError(f"float32_blocks_max_batch must be a positive int or None, got {max_batch!r}")
    for i in indices:
        if not -len(blocks) <= i < len(blocks):
            raise ConfigError(f"float32_blocks: block {i} does not exist; the model has {len(blocks)} blocks")
        if isinstance(blocks[i], InFloat32 | ByBatchSize):
            continue
        float32 = InFloat32(blocks[i])
        blocks[i] = float32 if max_batch is None else ByBatchSize(float32, copy.deepcopy(float32.module), max_batch)


class ByBatchSize(nn.Module):
    """Runs `small` on inputs of at most `max_batch` samples (dimension 0) and `large` on bigger ones: two
    versions of one function, e.g. a float32 block for single steps and its bfloat16 twin for a topological
    map's 64-goal batches, which the float32 block would make 65% slower (docs/benchmarks.md, "Session 16").
    Keyword arguments pass through."""

    def __init__(self, small: nn.Module, large: nn.Module, max_batch: int) -> None:
        super().__init__()
        self.small, self.large, self.max_batch = small, large, max_batch

    def forward(self, x: torch.Tensor, **kwargs) -> torch.Tensor:
        return (self.small if x.shape[0] <= self.max_batch else self.large)(x, **kwargs)

    def extra_repr(self) -> str:
        return f"max_batch={self.max_batch}"


class FusedHeads(nn.Module):
    """Every head's MLP (Linear, GELU, Linear, GELU, Linear, the same input and hidden widths) at once, in
    float32 with autocast off: one matmul for all first layers (their weights concatenated), one batched matmul
    each for the second and third layers (the third's outputs zero-padded to the widest), then each head's own
    `finish`. The same function as running the heads one by one, up to float32 summation order, in fewer calls
    (4 heads: 12 matmuls and 8 GELUs become 3 and 2, and one autocast switch instead of four): 8% of a bundled
    checkpoint's bf16 step (docs/benchmarks/s16/step_ab.py). Returns ``{name: output}`` in the heads' order."""

    def __init__(self, heads: nn.ModuleDict) -> None:
        super().__init__()
        if not self.fits(heads):
            raise ConfigError("FusedHeads: the heads are not all Linear-GELU-Linear-GELU-Linear MLPs of one width")
        self.heads = heads  # for `finish`; shared with the model, not copied
        mlps = [_unwrap(h).mlp for h in heads.values()]
        first, second, third = ([m[i] for m in mlps] for i in (0, 2, 4))
        self.hidden = first[0].out_features
        self.dims = [lin.out_features for lin in third]
        H, D = len(mlps), max(self.dims)
        w3, b3 = torch.zeros(H, self.hidden, D), torch.zeros(H, 1, D)
        for i, lin in enumerate(third):
            w3[i, :, : lin.out_features] = lin.weight.detach().t()
            b3[i, 0, : lin.out_features] = lin.bias.detach()
        as_buffer = {
            "w1": torch.cat([lin.weight.detach() for lin in first]),  # (H * hidden, in)
            "b1": torch.cat([lin.bias.detach() for lin in first]),
            "w2": torch.stack([lin.weight.detach().t() for lin in second]),  # (H, hidden, hidden), x @ w
            "b2": torch.stack([lin.bias.detach() for lin in second]).unsqueeze(1),
            "w3": w3,
            "b3": b3,
        }
        for name, t in as_buffer.items():
            self.register_buffer(name, t.float().contiguous().to(first[0].weight.device), persistent=False)

    @staticmethod
    def fits(heads: nn.ModuleDict) -> bool:
        """Whether every head is an MLP of the form `FusedHeads` computes, all of one input and hidden width."""
        shapes = set()
        for head in heads.values():
            head = _unwrap(head)
            mlp = getattr(head, "mlp", None)
            if not (hasattr(head, "finish") and isinstance(mlp, nn.Sequential) and len(mlp) == 5):
                return False
            kinds = [type(m) for m in mlp]
            if kinds != [nn.Linear, nn.GELU, nn.Linear, nn.GELU, nn.Linear]:
                return False
            if any(m.approximate != "none" for m in (mlp[1], mlp[3])) or any(mlp[i].bias is None for i in (0, 2, 4)):
                return False
            shapes.add((mlp[0].in_features, mlp[0].out_features, mlp[2].out_features, mlp[4].in_features))
        # one shape for all: (in, hidden, hidden, hidden)
        return len(shapes) == 1 and len(set(next(iter(shapes))[1:])) == 1

    def forward(self, feature: torch.Tensor) -> dict[str, torch.Tensor]:
        with torch.autocast(feature.device.type, enabled=False):
            f = feature.float()
            B, H = f.shape[0], len(self.dims)
            h = F.gelu(F.linear(f, self.w1, self.b1)).view(B, H, self.hidden).transpose(0, 1)  # (H, B, hidden)
            h = F.gelu(torch.baddbmm(self.b2, h, self.w2))
            out = torch.baddbmm(self.b3, h, self.w3)  # (H, B, widest)
            return {
                name: _unwrap(head).finish(out[i, :, :d])
                for i, ((name, head), d) in enumerate(zip(self.heads.items(), self.dims, strict=True))
            }


def _unwrap(module: nn.Module) -> nn.Module:
    return module.module if isinstance(module, InFloat32) else module


class InBfloat16(nn.Module):
    """Runs `module` (parameters cast to bfloat16) on a bfloat16 copy of its input; returns the input's dtype."""

    def __init__(self, module: nn.Module) -> None:
        super().__init__()
        self.module = module.to(torch.bfloat16)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.module(x.to(torch.bfloat16)).to(x.dtype)


def cpu_features() -> dict[str, bool]:
    """The CPU units the precisions depend on, as torch's own probes report them (False where this torch lacks one).

    ``amx``: AMX tiles (bf16 / int8 matrix units, Sapphire Rapids and later); ``avx512_bf16``: AVX512-BF16 dot
    products; ``native_bfloat16``: either of the two (see :func:`native_bfloat16`); ``int8_vnni``: AVX512-VNNI or
    AMX, which oneDNN's u8s8 int8 kernels need to not saturate (docs/benchmarks.md, "CPUs without AMX")."""
    amx = _cpu_probe("_is_amx_tile_supported")
    avx512_bf16 = _cpu_probe("_is_avx512_bf16_supported")
    return {"amx": amx, "avx512_bf16": avx512_bf16, "native_bfloat16": amx or avx512_bf16,
            "int8_vnni": amx or _cpu_probe("_is_vnni_supported")}  # fmt: skip


def _cpu_probe(name: str) -> bool:
    try:
        return bool(getattr(torch.cpu, name)())
    except (AttributeError, RuntimeError):  # an older torch without the probe
        return False


def native_bfloat16() -> bool:
    """Whether this CPU computes bfloat16 natively (AMX tiles or AVX512-BF16).

    oneDNN also runs bfloat16 on plain AVX-512 (``torch.ops.mkldnn._is_mkldnn_bf16_supported()`` says yes there),
    but by conversion to float32, slower than float32 itself: on a 2-core AVX-512 Xeon without either unit the
    bundled checkpoint's bf16 copy ran at 0.71x of a naive float32 model's speed and a 2048 matmul at 33-36
    GFLOP/s against float32's 120-179 (docs/benchmarks.md, "CPUs without AMX")."""
    return cpu_features()["native_bfloat16"]


def _bfloat16_is_fast(device: torch.device) -> bool:
    """CPU with native bfloat16 (AVX512-BF16 / AMX), where bf16 attention beats float32."""
    try:
        return device.type == "cpu" and native_bfloat16() and bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (RuntimeError, AttributeError):
        return False


def quantize_uint8(x: torch.Tensor) -> tuple[torch.Tensor, float, int]:
    """Asymmetric per-tensor uint8 quantization of `x` over its full range (which always includes 0):
    ``(q, scale, zero_point)`` with ``x ~ (q - zero_point) * scale``.

    Two passes over `x` (one `aminmax`, one vectorised `quantize_per_tensor`) and no copy: the uint8 tensor is
    a view of the quantized tensor's bytes. (``quantize_per_tensor_dynamic`` + ``int_repr`` takes four: separate
    min and max, then a copy; in a ViT-B int8 step that was 15 ms of about 80.)
    """
    x = x.detach().float()  # no copy for a float32 input
    lo, hi = torch.aminmax(x)
    lo, hi = min(float(lo), 0.0), max(float(hi), 0.0)
    scale = max((hi - lo) / 255.0, 1e-8)
    zero_point = min(255, max(0, round(-lo / scale)))
    q = torch.quantize_per_tensor(x, scale, zero_point, torch.quint8)
    u8 = torch.empty((0,), dtype=torch.uint8, device=q.device)
    return u8.set_(q.untyped_storage(), q.storage_offset(), q.size(), q.stride()), scale, zero_point


def quantize_uint8_per_sample(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """`quantize_uint8` for each sample of a batch on its own: ``(q, scale, zero_point)`` with (B,) float32 scales
    and (B,) integer zero points (float32), ``x[b] ~ (q[b] - zero_point[b]) * scale[b]``; each sample's range
    includes 0. Per-sample minima and maxima, then two passes over `x`: the affine map onto [0, 255] and one
    ``quantize_per_tensor`` with scale 1 that rounds it (torch's ``quantize_per_channel`` over the batch axis is
    not vectorised: about 30 times slower here)."""
    x = x.detach().float()
    B = x.shape[0]
    flat = x.reshape(B, -1)
    lo, hi = flat.amin(1), flat.amax(1)  # two vectorised reductions: aminmax(dim=1) is not, here (2-7x slower)
    lo, hi = lo.clamp(max=0.0), hi.clamp(min=0.0)
    scale = ((hi - lo) / 255.0).clamp_(min=1e-8)
    zero_point = torch.round(-lo / scale).clamp_(0, 255)
    shape = (B,) + (1,) * (x.dim() - 1)
    q = torch.quantize_per_tensor(torch.addcmul(zero_point.view(shape), x, (1.0 / scale).view(shape)), 1.0, 0,
                                  torch.quint8)  # fmt: skip
    u8 = torch.empty((0,), dtype=torch.uint8, device=q.device)
    return u8.set_(q.untyped_storage(), q.storage_offset(), q.size(), q.stride()), scale, zero_point


class Int8Linear(nn.Module):
    """An int8 Linear on oneDNN: weights quantized once per output channel (symmetric, [-127, 127]), the input
    quantized on each call, one ``onednn::qlinear_pointwise`` call.

    ``forward(x)`` approximates ``F.linear(x, weight, bias)`` (followed by the exact GELU with ``gelu=True``),
    returned in `out_dtype`. An unbatched input (2-d, or a batch of one) is quantized per tensor
    (`quantize_uint8`), and dequantization, bias and GELU happen in the matmul's epilogue. A batch of B > 1
    samples (3-d input, batch first) is quantized per sample (`quantize_uint8_per_sample`), so that no sample's
    result depends on the others in the call (one scale for the whole batch would be set by its widest sample);
    oneDNN then returns the raw products and the per-sample dequantization, bias and GELU follow as separate
    passes. Compared with torch.ao's dynamic quantization on the same CPU this skips a separate GELU pass and
    uses the full 8-bit range for the activations (about half the error: ``docs/benchmarks/int8_probe.py``).
    Inference only.
    """

    def __init__(self, linear: nn.Linear, *, gelu: bool = False, out_dtype: torch.dtype = torch.float32) -> None:
        super().__init__()
        self.in_features, self.out_features = linear.in_features, linear.out_features
        weight = linear.weight.detach().float()
        scale = weight.abs().amax(1).clamp_min(1e-12) / 127.0
        qweight = torch.round(weight / scale[:, None]).clamp_(-127, 127).to(torch.int8)
        self.packed = torch.ops.onednn.qlinear_prepack(qweight, None)
        self.weight_scale = scale
        self.weight_sums = qweight.float().sum(1) * scale  # (out,): a zero point's share of each output
        self.weight_zero_point = torch.zeros(self.out_features, dtype=torch.int64)
        self.bias = None if linear.bias is None else linear.bias.detach().float().clone()
        self.out_dtype = out_dtype
        self.post_op, self.algorithm = ("gelu", "none") if gelu else ("none", "")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 3 and x.shape[0] > 1:
            y = self._per_sample(x)
            return (F.gelu(y) if self.post_op == "gelu" else y).to(self.out_dtype)
        qx, scale, zero_point = quantize_uint8(x)
        return torch.ops.onednn.qlinear_pointwise(
            qx, scale, zero_point, self.packed, self.weight_scale, self.weight_zero_point,
            self.bias, 1.0, 0, self.out_dtype, self.post_op, [], self.algorithm)

    def _per_sample(self, x: torch.Tensor) -> torch.Tensor:
        """float32 ``F.linear(x, weight, bias)`` of a (B, T, in) batch, each sample quantized on its own."""
        qx, scale, zero_point = quantize_uint8_per_sample(x)
        raw = torch.ops.onednn.qlinear_pointwise(  # sum_k q[b, t, k] * w[n, k]: scale 1, zero point 0
            qx, 1.0, 0, self.packed, self.weight_scale, self.weight_zero_point,
            None, 1.0, 0, torch.float32, "none", [], "")
        shift = (scale * zero_point)[:, None, None] * -self.weight_sums  # (B, 1, out)
        if self.bias is not None:
            shift = shift + self.bias
        return raw.mul_(scale[:, None, None]).add_(shift)  # in place: a fresh output costs page faults here

    def add_to(self, x: torch.Tensor, other: torch.Tensor) -> torch.Tensor:
        """``other + forward(x)`` (float32 `other`, no GELU), the addition in the matmul's epilogue."""
        if x.dim() == 3 and x.shape[0] > 1:
            return self._per_sample(x).add_(other)
        qx, scale, zero_point = quantize_uint8(x)
        other = other.float().contiguous()  # the post-op reads `other` densely (no copy when it already is)
        return torch.ops.onednn.qlinear_pointwise.binary(
            qx, scale, zero_point, self.packed, self.weight_scale, self.weight_zero_point, other,
            self.bias, 1.0, 0, torch.float32, 1.0, 0, "add", 1.0, "none", [], "")

    def extra_repr(self) -> str:
        return (f"in_features={self.in_features}, out_features={self.out_features}, "
                f"post_op={self.post_op}, out_dtype={self.out_dtype}")


class Int8Block(nn.Module):
    """A transformer `Block` for inference with its four Linear layers as `Int8Linear`s, in fewer passes:

    * the attention's ``1/sqrt(head_dim)`` is folded into the query rows of ``qkv`` (and any LayerScale into
      ``proj`` / ``fc2``) before the weights are quantized;
    * attention is ``softmax(q k^T) v`` in `attn_dtype` as three kernels (two batched matmuls and one
      softmax over the score rows): an int8 ViT-B model call 62.3 against 68.4 ms with the fused flash
      kernel on this project's 2-core machine (docs/benchmarks/kernel_probe.py); the scores are rounded to
      `attn_dtype` before the softmax (flash keeps them float32), which costs some accuracy
      (docs/benchmarks.md, "Session 9");
    * both residual adds happen in the ``proj`` / ``fc2`` matmul's epilogue (oneDNN binary post-op).

    ``forward(x, first_only=...)`` computes what `Block.forward` does, with int8 matmuls. Setting
    ``fused_attention = True`` swaps in the fused flash kernel (float32 scores inside: closer to float32,
    slower here; docs/benchmarks/kernel_probe.py and int8_error_probe.py compare the two).
    """

    fused_attention: bool = False

    def __init__(self, block: Block, *, attn_dtype: torch.dtype) -> None:
        super().__init__()
        block = copy.deepcopy(block).float()
        attn, mlp = block.attn, block.mlp
        C = attn.qkv.in_features
        self.num_heads, self.attn_dtype = attn.num_heads, attn_dtype
        with torch.no_grad():
            scale = (C // attn.num_heads) ** -0.5
            attn.qkv.weight[:C] *= scale
            if attn.qkv.bias is not None:
                attn.qkv.bias[:C] *= scale
            for ls, linear in ((block.ls1, attn.proj), (block.ls2, mlp.fc2)):
                if isinstance(ls, nn.Identity):
                    continue
                linear.weight.mul_(ls.gamma[:, None])
                if linear.bias is not None:
                    linear.bias.mul_(ls.gamma)
        self.norm1, self.norm2 = block.norm1, block.norm2
        self.qkv = Int8Linear(attn.qkv, out_dtype=attn_dtype)
        self.proj = Int8Linear(attn.proj)
        self.fc1 = Int8Linear(mlp.fc1, gelu=_is_exact_gelu(mlp.act))
        self.act = nn.Identity() if self.fc1.post_op == "gelu" else mlp.act
        self.fc2 = Int8Linear(mlp.fc2)

    def forward(self, x: torch.Tensor, *, first_only: bool = False) -> torch.Tensor:
        B, T, C = x.shape
        h, d = self.num_heads, C // self.num_heads
        qkv = self.qkv(self.norm1(x)).view(B, T, 3, h, d).permute(2, 0, 3, 1, 4)  # (3, B, h, T, d)
        q, k, v = (t.reshape(B * h, T, d) for t in qkv.unbind(0))  # views when B = 1
        if first_only:
            q, x = q[:, :1], x[:, :1]
        if self.fused_attention:  # 4-d inputs: the fused CPU kernel takes (B, h, T, d) only
            q4, k4, v4 = (t.unflatten(0, (B, h)) for t in (q, k, v))
            y = F.scaled_dot_product_attention(q4, k4, v4, scale=1.0).flatten(0, 1)  # the scale is already in q
        else:
            y = torch.bmm(torch.softmax(torch.bmm(q, k.transpose(1, 2)), dim=-1), v)  # (B * h, Tq, d)
        Tq = y.shape[1]
        # one pass from (B, h, Tq, d) in attn_dtype to the (B, Tq, C) float32 that proj quantizes
        y = torch.empty(B, Tq, h, d, dtype=torch.float32).copy_(y.view(B, h, Tq, d).transpose(1, 2)).view(B, Tq, C)
        x = self.proj.add_to(y, x)
        return self.fc2.add_to(self.act(self.fc1(self.norm2(x))), x)


def _quantize_linears(module: nn.Module, *, qkv_dtype: torch.dtype) -> None:
    """Replace the Linear layers under `module` by `Int8Linear`s (a following GELU folded in); an attention's
    ``qkv`` layer returns `qkv_dtype`, the others float32."""

    def make(parent: nn.Module, name: str, linear: nn.Linear, gelu: bool) -> Int8Linear:
        out_dtype = qkv_dtype if isinstance(parent, Attention) and name == "qkv" else torch.float32
        return Int8Linear(linear, gelu=gelu, out_dtype=out_dtype)

    _replace_linears(module, make)


@functools.cache
def _onednn_int8_works() -> bool:
    """Whether `Int8Linear` runs in this torch build and is close to the float32 layer (x86 CPU builds; not on
    CPUs without VNNI, where oneDNN's uint8 x int8 kernels saturate their 16-bit sums); checked once per process."""
    try:
        # fork_rng leaves the caller's RNG alone; torch warns once per process that quantized tensors (here
        # only the transient ones inside `quantize_uint8` / `quantize_uint8_per_sample`) are deprecated: the
        # probe takes those warnings. Both paths are probed: one sample (epilogue post-ops) and a batch.
        with torch.random.fork_rng(devices=[]), torch.inference_mode(), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            torch.manual_seed(0)
            probe = nn.Linear(64, 48)
            ok = True
            for x in (torch.randn(1, 5, 64), torch.randn(2, 5, 64)):
                expected = nn.functional.gelu(probe(x))
                got = Int8Linear(probe, gelu=True)(x)
                other = torch.randn(*x.shape[:2], 48)
                added = Int8Linear(probe).add_to(x, other)  # the residual post-op `Int8Block` uses
                ok = ok and (got.shape == expected.shape and float((got - expected).abs().max()) < 0.05
                             and float((added - other - probe(x)).abs().max()) < 0.05)
        return ok
    except (RuntimeError, AttributeError, TypeError, NotImplementedError):
        return False


def int8_engine() -> str | None:
    """The quantized engine `int8_copy` uses on this machine, or ``None`` if torch has none."""
    supported = torch.backends.quantized.supported_engines
    return next((e for e in _INT8_ENGINES if e in supported), None)


def int8_copy(model: nn.Module) -> nn.Module:
    """A CPU copy of `model` with the encoder's Linear layers dynamically quantized to int8 (heads float32).

    Weights are quantized per output channel (symmetric), activations per tensor at run time: each transformer
    block an `Int8Block` (oneDNN `Int8Linear`s, GELU and residual adds fused) where this torch build has
    oneDNN's quantized ops, torch.ao's ``quantize_dynamic`` otherwise. Where the CPU has native bfloat16,
    attention and the patch embedding run in bfloat16 (else float32); everything else is float32. The last
    block computes the CLS token alone (`PigNavModel.cls_only_last_block`).
    """
    fast_bf16 = _bfloat16_is_fast(next(model.parameters()).device)
    fp32 = copy.deepcopy(model).float().cpu().eval()
    _cls_only_last_block(fp32)
    _motion_in_float32(fp32)  # both int8 paths: never quantized
    if _onednn_int8_works():
        _heads_in_float32(fp32)  # the heads' one-row matmuls are faster (and exact) in float32
        attn_dtype = torch.bfloat16 if fast_bf16 else torch.float32
        with torch.no_grad():
            _int8_blocks(fp32, attn_dtype=attn_dtype)
            _quantize_linears(fp32, qkv_dtype=attn_dtype)  # any Linear left outside the blocks
        fast = fp32
    else:
        fast = _quantize_dynamic(fp32)
    if fast_bf16:
        if _packing_works(torch.device("cpu")):
            with torch.no_grad():
                _pack_patch_embeds(fast)
        for module in list(fast.modules()):
            if isinstance(module, Attention):
                module.sdpa_dtype = torch.bfloat16
            for name, child in module.named_children():
                if type(child) is nn.Conv2d:
                    setattr(module, name, InBfloat16(child))
    for p in fast.parameters():
        p.requires_grad_(False)
    return fast.eval()


def _int8_blocks(module: nn.Module, *, attn_dtype: torch.dtype) -> None:
    """Replace every `Block` under `module` by an `Int8Block`."""
    _replace_each(module, Block, lambda block: Int8Block(block, attn_dtype=attn_dtype))


def _quantize_dynamic(fp32: nn.Module) -> nn.Module:
    """torch.ao's dynamic quantization of the encoder's Linear layers (the fallback of `int8_copy`)."""
    engine = int8_engine()
    if engine is None:
        raise ConfigError("this torch build has no quantized CPU engine for dtype='int8'; use 'bfloat16' or 'float32'")
    from torch.ao.quantization import per_channel_dynamic_qconfig, quantize_dynamic

    previous = torch.backends.quantized.engine
    torch.backends.quantized.engine = engine  # the engine only matters when the weights are packed
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # torch.ao.quantization's deprecation notice
            # the encoder's Linear layers only: the heads' one-row matmuls are faster (and exact) in float32
            spec = {"blocks" if hasattr(fp32, "blocks") else nn.Linear: per_channel_dynamic_qconfig}
            return quantize_dynamic(fp32, spec, dtype=torch.qint8)
    finally:
        torch.backends.quantized.engine = previous
