"""Probe: does torch.compile (inductor, freezing) speed up the ViT-B/16 224 px bfloat16 model call?

Times the Policy's packed bf16 eager copy against ``torch.compile`` of either that copy (``packed``, default)
or of the float32 model under bf16 autocast (``float32``; ``autotune``: the same with inductor's
``max_autotune`` and its C++ AMX GEMM templates, which fuse bias / GELU / casts into the matmuls),
interleaved (`pignav_sdk.bench.time_interleaved`, about 8 s), 2 threads, random weights and inputs (seed 0);
prints the compile time, max |difference| per head (normalised units) and the medians.

    python docs/benchmarks/compile_probe.py [packed|float32|autotune]
"""

import sys
import time

import torch
import torch._inductor.config as inductor_config

from pignav_sdk.bench import load_policy, time_interleaved

torch.set_num_threads(2)
pol, _ = load_policy("base", image_size=224, dtype="bfloat16")
m = pol._inference_model()
torch.manual_seed(0)
obs, goal = torch.randn(1, 3, 224, 224), torch.randn(1, 3, 224, 224)


def eager():
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        return m(obs, goal)


inductor_config.freezing = True
inductor_config.cpp.weight_prepack = True
target = sys.argv[1] if len(sys.argv) > 1 else "packed"
if target == "autotune":
    inductor_config.max_autotune = True
    inductor_config.max_autotune_gemm_backends = "CPP,ATEN"
t0 = time.time()
cm = torch.compile(m if target == "packed" else pol.model)


def compiled():
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        return cm(obs, goal)


a = compiled()
print("target", target, "compile s", round(time.time() - t0, 1), flush=True)
b = eager()
print("max |compiled - eager|", {k: float((a[k].float() - b[k].float()).abs().max()) for k in a})
timings = time_interleaved({"eager": eager, "compiled": compiled}, seconds=8.0, warmup=3)
print("median ms", {k: round(v["p50_ms"], 1) for k, v in timings.items()})
