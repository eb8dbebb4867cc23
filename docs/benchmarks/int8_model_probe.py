"""Probe: the whole int8 model call, oneDNN `Int8Linear` copy (what ``Policy(dtype="int8")`` runs) against the
torch.ao ``quantize_dynamic`` copy it replaced (now the fallback), interleaved in one run.

ViT-B/16 at 224 px by default (``base``; or a bundled name / checkpoint directory), 2 threads, random inputs
(seed 0; a random-weight model for a size preset). Prints each copy's model-call median (ms) and its max
|difference| from the float32 model per head (normalised units), for the same inputs.

    python docs/benchmarks/int8_model_probe.py [base|NAME_OR_DIR]
"""

import sys

import torch

import pignav_sdk.precision as precision
from pignav_sdk.bench import load_policy, time_interleaved

torch.set_num_threads(2)
target = sys.argv[1] if len(sys.argv) > 1 else "base"
pol, weights = load_policy(target, dtype="float32")
fp32 = pol.model.eval()
onednn = precision.int8_copy(fp32)
works = precision._onednn_int8_works
precision._onednn_int8_works = lambda: False
try:
    fallback = precision.int8_copy(fp32)
finally:
    precision._onednn_int8_works = works
assert any(isinstance(m, precision.Int8Linear) for m in onednn.modules()), "oneDNN int8 not available here"
size = pol.config.image_size
torch.manual_seed(0)
obs, goal = torch.randn(1, 3, size, size), torch.randn(1, 3, size, size)
with torch.inference_mode():
    ref = fp32(obs, goal)
    for name, m in (("onednn Int8Linear", onednn), ("torch.ao quantize_dynamic", fallback)):
        out = m(obs, goal)
        print(name, "max |int8 - float32|", {k: round(float((out[k].float() - ref[k]).abs().max()), 4) for k in ref})


def call(m):
    def run():
        with torch.inference_mode():
            return m(obs, goal)

    return run


timings = time_interleaved({"onednn": call(onednn), "quantize_dynamic": call(fallback)}, seconds=12.0, warmup=3)
print(target, weights, f"{size} px", "median ms", {k: round(v["p50_ms"], 2) for k, v in timings.items()})
