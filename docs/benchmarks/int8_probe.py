"""Probe: can eager int8 Linear layers beat the SDK's `quantized::linear_dynamic` on ViT-B/16's shapes?

For each of a ViT-B block's four Linear shapes (393 tokens; qkv, proj, fc1 + GELU, fc2), 2 threads, random
weights and inputs (seed 0), times interleaved (median of 30 rounds of 5 calls, ms):

* ``dyn``: `torch.ao` dynamic quantization, per-channel weights, oneDNN engine (what ``Policy(dtype="int8")`` runs);
* ``onednn`` / ``onednn_bf``: `torch.ops.onednn.qlinear_pointwise` (activations quantized per tensor at run
  time, GELU fused into the epilogue for fc1), float32 / bfloat16 output;
* ``intmm``: `torch._int_mm` with per-token activation scales, quantize / dequantize in eager ops;
* ``quantize_only``: the run-time activation quantization alone (`quantize_per_tensor_dynamic` + `int_repr`).

It prints each path's max error relative to the float32 layer and the per-layer sums.

    python docs/benchmarks/int8_probe.py
"""

import time
import warnings

import torch
import torch.nn.functional as F

warnings.simplefilter("ignore")  # torch.ao.quantization's deprecation notice
torch.set_num_threads(2)
torch.backends.quantized.engine = "onednn"
from torch.ao.quantization import per_channel_dynamic_qconfig, quantize_dynamic  # noqa: E402


def interleaved(fns, rounds=30, inner=5):
    res = {k: [] for k in fns}
    for f in fns.values():
        for _ in range(3):
            f()
    for _ in range(rounds):
        for k, f in fns.items():
            t = time.perf_counter()
            for _ in range(inner):
                f()
            res[k].append((time.perf_counter() - t) / inner * 1e3)
    return {k: round(sorted(v)[len(v) // 2], 3) for k, v in res.items()}


M = 393


def probe(K: int, N: int, post: str) -> dict[str, float]:
    torch.manual_seed(0)
    lin, x = torch.nn.Linear(K, N), torch.randn(1, M, K)
    ref = F.gelu(lin(x)) if post == "gelu" else lin(x)
    qd = quantize_dynamic(torch.nn.Sequential(lin), {torch.nn.Linear: per_channel_dynamic_qconfig}, dtype=torch.qint8)
    w, b = lin.weight.detach(), lin.bias.detach()
    ws = w.abs().amax(1) / 127
    wq = torch.round(w / ws[:, None]).clamp(-127, 127).to(torch.int8)
    wzp = torch.zeros(N, dtype=torch.int64)
    packed = torch.ops.onednn.qlinear_prepack(wq, [M, K])
    alg = "none" if post == "gelu" else ""

    def dyn():
        y = qd(x)
        return F.gelu(y) if post == "gelu" else y

    def onednn(out_dtype=torch.float32):
        qx = torch.quantize_per_tensor_dynamic(x.reshape(-1, K), torch.quint8, False)
        return torch.ops.onednn.qlinear_pointwise(qx.int_repr(), qx.q_scale(), qx.q_zero_point(), packed, ws, wzp,
                                                  b, 1.0, 0, out_dtype, post, [], alg)

    def intmm():
        x2 = x.reshape(-1, K)
        s = x2.abs().amax(-1, keepdim=True).div_(127)
        y = torch.addcmul(b, torch._int_mm(torch.round(x2 / s).to(torch.int8), wq.t()).float(), s * ws)
        return F.gelu(y) if post == "gelu" else y

    fns = {"dyn": dyn, "onednn": onednn, "onednn_bf": lambda: onednn(torch.bfloat16), "intmm": intmm}
    with torch.inference_mode():
        errs = {k: round(float((f().float().reshape(ref.shape) - ref).abs().max() / ref.abs().max()), 4)
                for k, f in fns.items()}
        fns["quantize_only"] = lambda: torch.quantize_per_tensor_dynamic(x, torch.quint8, False).int_repr()
        times = interleaved(fns)
    print(f"{K}x{N}{' +gelu' if post == 'gelu' else ''}: ms {times}  max rel. error {errs}", flush=True)
    return times


totals: dict[str, float] = {}
for shape in [(768, 2304, "none"), (768, 768, "none"), (768, 3072, "gelu"), (3072, 768, "none")]:
    for k, v in probe(*shape).items():
        totals[k] = round(totals.get(k, 0.0) + v, 3)
print("per block (sum of the four), ms:", totals)
