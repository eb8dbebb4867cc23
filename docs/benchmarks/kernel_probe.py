"""Probe: the two kernel choices of session 9, timed where they run (2 threads, random inputs, seed 0).

* attention inside the int8 ViT-B/16 model: `Int8Block`'s three kernels (bmm, softmax, bmm; the scale folded
  into q; scores rounded to bf16) against the same blocks calling the fused flash kernel
  (`F.scaled_dot_product_attention`, float32 scores inside), whole model calls interleaved; max |difference|
  of the outputs (normalised units); then the two attention variants alone, one layer;
* the patch embedding of one 224 px image: oneDNN's bf16 convolution (as autocast runs it) against
  `PackedPatchEmbed` (one packed bf16 matmul over the flattened patches), and float32 for scale.

Interleaved (`pignav_sdk.bench.time_interleaved`); prints medians in ms.

    python docs/benchmarks/kernel_probe.py
"""

import warnings

import torch
import torch.nn.functional as F

from pignav_sdk.bench import load_policy, time_interleaved
from pignav_sdk.modeling.vit import PatchEmbed
from pignav_sdk.precision import Int8Block, PackedPatchEmbed

warnings.simplefilter("ignore")  # torch's one-time notice that quantized tensors are deprecated
torch.set_num_threads(2)
torch.manual_seed(0)


three, _ = load_policy("base", image_size=224, dtype="int8")
flash, _ = load_policy("base", image_size=224, dtype="int8")
blocks = [m for m in flash._inference_model().modules() if isinstance(m, Int8Block)]
if not blocks:
    raise SystemExit("this torch build has no oneDNN int8 linear: nothing to compare")
for block in blocks:
    block.fused_attention = True
obs, goal = torch.rand(1, 3, 224, 224), torch.rand(1, 3, 224, 224)
a, b = three.predict_normalized(obs, goal), flash.predict_normalized(obs, goal)
diff = {k: round(float((a[k] - b[k]).abs().max()), 4) for k in a}
print("int8 ViT-B, max |three kernels - flash| (normalised):", diff)
t = time_interleaved({"three kernels": lambda: three.predict_normalized(obs, goal),
                      "flash": lambda: flash.predict_normalized(obs, goal)}, seconds=15.0, warmup=3)
print("int8 ViT-B model call, median ms:", {k: round(v["p50_ms"], 2) for k, v in t.items()})

# the same two attention variants alone, one layer (qkv output layout, 12 heads, 393 tokens)
T, H, d = 393, 12, 64
qkv = torch.randn(1, T, 3, H, d).bfloat16()


def alone_flash():
    with torch.inference_mode():
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)
        return F.scaled_dot_product_attention(q, k, v, scale=1.0)


def alone_three():
    with torch.inference_mode():
        q, k, v = (t.reshape(H, T, d) for t in qkv.permute(2, 0, 3, 1, 4).unbind(0))
        return torch.bmm(torch.softmax(torch.bmm(q, k.transpose(1, 2)), dim=-1), v)


t = time_interleaved({"three kernels": alone_three, "flash": alone_flash}, seconds=6.0, warmup=3)
print("attention alone, one layer, median ms:", {k: round(v["p50_ms"], 3) for k, v in t.items()})

embed = PatchEmbed(16, 768).eval()
packed = PackedPatchEmbed(embed)
image = torch.randn(1, 3, 224, 224)


def conv_bf16():
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        return embed(image)


def matmul_bf16():
    with torch.inference_mode():
        return packed(image)


def conv_f32():
    with torch.inference_mode():
        return embed(image)


ref = conv_f32()
for name, fn in (("conv bf16", conv_bf16), ("packed matmul bf16", matmul_bf16)):
    print(f"patch embedding max |{name} - float32| / max |float32|:",
          round(float((fn().float() - ref).abs().max() / ref.abs().max()), 5))
t = time_interleaved({"conv float32": conv_f32, "conv bf16": conv_bf16, "packed matmul bf16": matmul_bf16},
                     seconds=6.0, warmup=3)
print("patch embedding, one 224 px image, median ms:", {k: round(v["p50_ms"], 3) for k, v in t.items()})
