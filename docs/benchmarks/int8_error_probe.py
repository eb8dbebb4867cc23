"""Probe: where the int8 copy's deviation from float32 comes from, on a trained checkpoint and real frames.

(Also the bf16 copy with its patch embedding in bf16, as before session 9, against the Policy's, which keeps it
float32.)

Builds `Policy(dtype="int8")` copies of a checkpoint and puts one part back in float32 at a time (each kind
of Linear layer of every `Int8Block`; or the attention with float32 scores, as the fused flash kernel keeps
them), then prints each copy's deviation from float32 (`pignav_sdk.bench.deviation`, one `step_batch` over
the frame pairs) and the largest / median per-channel input magnitude of each Linear kind (outlier channels
would call for per-channel smoothing). Then the bound that any int8 scheme of this kind has on this model:
float32 copies whose Linear layers fake-quantize (round to the int8 grid and back, all arithmetic float32)
their weights only (per output channel, as `Int8Linear` does), and also their inputs per tensor (as oneDNN's
int8 matmul takes them), per image of the batch, or per token (the finest scale a dynamic scheme could use).
Single thread of numbers, no timing.

    python docs/benchmarks/int8_error_probe.py FRAMES_DIR [CHECKPOINT] [PAIRS]

FRAMES_DIR: simulator frames (`docs/benchmarks/s9/run.sh` generates them); CHECKPOINT defaults to
pignav-sim-apt0, PAIRS to 48.
"""

import copy
import sys
import warnings

import torch
import torch.nn.functional as F
from torch import nn

from pignav_sdk import Policy
from pignav_sdk.bench import deviation, load_frame_pairs
from pignav_sdk.precision import Int8Block, WeightsWatch, bfloat16_copy

warnings.simplefilter("ignore")
frames, name = sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "pignav-sim-apt0"
pairs = int(sys.argv[3]) if len(sys.argv) > 3 else 48
obs, goals = load_frame_pairs(frames, pairs)
ref = Policy.from_pretrained(name)
expected = ref.step_batch(obs, goals)
LAYERS = ("qkv", "proj", "fc1", "fc2")


class Float32Linear(nn.Module):
    """Stands in for an `Int8Linear` (same forward / add_to interface) with the float32 layer."""

    def __init__(self, linear: nn.Linear, *, gelu: bool, out_dtype: torch.dtype, q_scale: float | None = None):
        super().__init__()
        self.linear, self.gelu, self.out_dtype = copy.deepcopy(linear).float(), gelu, out_dtype
        self.post_op = "gelu" if gelu else "none"
        if q_scale is not None:  # Int8Block folds 1/sqrt(d) into the query rows
            with torch.no_grad():
                C = self.linear.in_features
                self.linear.weight[:C] *= q_scale
                self.linear.bias[:C] *= q_scale

    def forward(self, x):
        y = self.linear(x.float())
        return (F.gelu(y) if self.gelu else y).to(self.out_dtype)

    def add_to(self, x, other):
        return other + self.linear(x.float())


def int8_policy(float_layers=(), float32_scores=False):
    policy = Policy(ref.model, dtype="int8")
    blocks = [m for m in policy._inference_model().modules() if isinstance(m, Int8Block)]
    if not blocks:
        sys.exit("this torch build has no oneDNN int8 linear: nothing to probe")
    for src, block in zip(ref.model.blocks, blocks, strict=True):
        d = src.attn.qkv.in_features // src.attn.num_heads
        layers = {"qkv": src.attn.qkv, "proj": src.attn.proj, "fc1": src.mlp.fc1, "fc2": src.mlp.fc2}
        for layer in float_layers:
            setattr(block, layer, Float32Linear(
                layers[layer], gelu=layer == "fc1", out_dtype=block.qkv.out_dtype if layer == "qkv" else torch.float32,
                q_scale=d**-0.5 if layer == "qkv" else None))
        block.fused_attention = float32_scores  # the fused flash kernel keeps the scores in float32
    return policy


def show(label, policy):
    d = deviation(expected, policy.step_batch(obs, goals))
    print(f"{label:<44} waypoints max {d['waypoints_cm_max']:6.3f} cm  mean {d['waypoints_cm_mean']:6.3f} cm  "
          f"distance max {d['distance_m_max']:.3f} m", flush=True)


print(f"{name}, {len(obs)} frame pairs from {frames}")
show("bfloat16", Policy(ref.model, dtype="bfloat16"))
bf16_embed = Policy(ref.model, dtype="bfloat16")
bf16_embed._fast = (WeightsWatch(ref.model), bfloat16_copy(ref.model, heads_in_float32=True))  # bf16 embedding too
show("bfloat16, patch embedding bf16 too", bf16_embed)
show("int8", int8_policy())
show("int8, attention scores float32", int8_policy(float32_scores=True))
for layer in LAYERS:
    show(f"int8, {layer} float32", int8_policy((layer,)))
show("int8 copy, every Linear float32", int8_policy(LAYERS))
show("int8 copy, every Linear float32, scores float32", int8_policy(LAYERS, True))

inputs = {}


def record(key):
    def hook(module, args, out):
        x = args[0]
        inputs.setdefault(key, []).append(x.reshape(-1, x.shape[-1]).abs().amax(0))  # per-channel max

    return hook


hooks = [getattr(b.attn if layer in ("qkv", "proj") else b.mlp, layer).register_forward_hook(record(layer))
         for b in ref.model.blocks for layer in LAYERS]
with torch.inference_mode():
    o, g = ref.preprocess(obs)[0], ref.preprocess(goals)[0]
    ref.model(o, g)
for h in hooks:
    h.remove()
for layer in LAYERS:
    channel_max = torch.stack(inputs[layer]).amax(0)
    print(f"{layer} input: largest channel max {float(channel_max.max()):.2f}, median channel max "
          f"{float(channel_max.median()):.2f}")


class FakeQuantLinear(nn.Module):
    """float32 Linear whose weight is rounded to int8 per output channel and whose input to uint8 with one
    scale per tensor / per image / per token (``per=None``: the input stays float32)."""

    def __init__(self, linear: nn.Linear, per: str | None):
        super().__init__()
        w = linear.weight.detach().float()
        scale = w.abs().amax(1, keepdim=True).clamp_min(1e-12) / 127.0
        self.weight = nn.Parameter(torch.round(w / scale).clamp(-127, 127) * scale, requires_grad=False)
        self.bias, self.per = linear.bias, per

    def forward(self, x):
        if self.per is not None:
            dims = {"tensor": tuple(range(x.dim())), "image": tuple(range(1, x.dim())), "token": (-1,)}[self.per]
            lo = x.amin(dims, keepdim=True).clamp_max(0)
            hi = x.amax(dims, keepdim=True).clamp_min(0)
            scale = ((hi - lo) / 255.0).clamp_min(1e-8)
            zero = torch.round(-lo / scale)
            x = (torch.clamp(torch.round(x / scale) + zero, 0, 255) - zero) * scale
        return F.linear(x, self.weight, self.bias)


def fake_quant_policy(per):
    model = copy.deepcopy(ref.model)
    for b in model.blocks:
        for parent, layer in ((b.attn, "qkv"), (b.attn, "proj"), (b.mlp, "fc1"), (b.mlp, "fc2")):
            setattr(parent, layer, FakeQuantLinear(getattr(parent, layer), per))
    return Policy(model)


print("float32 copies, every Linear fake-quantized (int8 weights per output channel):")
show("  weights only", fake_quant_policy(None))
show("  + inputs per tensor (the whole batch)", fake_quant_policy("tensor"))
show("  + inputs per image", fake_quant_policy("image"))
show("  + inputs per token", fake_quant_policy("token"))
