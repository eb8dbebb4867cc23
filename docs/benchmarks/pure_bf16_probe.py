"""Probe: the Policy's packed bf16 copy (float32 residual stream and LayerNorm under autocast) vs the same copy with
the residual stream and LayerNorm in bf16 too ("pure"). ViT-B/16 224 px, random weights and inputs (seed 0), 2 threads,
interleaved (`pignav_sdk.bench.time_interleaved`, about 8 s); prints max |difference| from float32 per head
(normalised units) and the medians in ms.

    python docs/benchmarks/pure_bf16_probe.py
"""

import torch

from pignav_sdk.bench import load_policy, time_interleaved
from pignav_sdk.precision import bfloat16_copy

torch.set_num_threads(2)
pol, _ = load_policy("base", image_size=224, dtype="bfloat16")
m = pol._inference_model()
pure = bfloat16_copy(pol.model, heads_in_float32=True)
for mod in pure.modules():
    if isinstance(mod, torch.nn.LayerNorm):
        mod.to(torch.bfloat16)
for n, p in list(pure.named_parameters()):
    if "heads" not in n:
        p.data = p.data.to(torch.bfloat16)
for n, b in pure.named_buffers():
    if "heads" not in n and b.is_floating_point():
        b.data = b.data.to(torch.bfloat16)
torch.manual_seed(0)
obs, goal = torch.randn(1, 3, 224, 224), torch.randn(1, 3, 224, 224)
obs_bf, goal_bf = obs.bfloat16(), goal.bfloat16()


def f32():
    with torch.inference_mode():
        return pol.model(obs, goal)


def eager():
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        return m(obs, goal)


def pure_f():
    with torch.inference_mode():
        return pure(obs_bf, goal_bf)


a, b, c = f32(), eager(), pure_f()
print("eager vs f32", {k: float((b[k].float() - a[k]).abs().max()) for k in a})
print("pure vs f32", {k: float((c[k].float() - a[k]).abs().max()) for k in a})
timings = time_interleaved({"eager": eager, "pure": pure_f}, seconds=8.0, warmup=3)
print("median ms", {k: round(v["p50_ms"], 1) for k, v in timings.items()})
