"""Session 16: `Policy.step` time of the bundled checkpoint's bfloat16 copy, session 15's against session 16's,
interleaved call by call in one run (this machine is shared and noisy: only same-run ratios mean much).

    python docs/benchmarks/s16/step_ab.py [--model pignav-sim-apt0] [--rounds 2000] [--json OUT]

Variants (all the same `Policy.step` on two 480 x 640 uint8 frames, preprocessing included):
  float32                      the float32 model itself;
  bf16, session 15             heads each in their own `InFloat32`, the float32 patch-embedding convolution,
                               every block bfloat16;
  bf16, fused heads            `FusedHeads` instead;
  bf16, + matmul embedding     and `Float32PatchEmbed` instead of the convolution;
  bf16, session 16 (shipped)   what `Policy(dtype="bfloat16")` now builds: those two, and block 0 float32.
Prints p50 / p10 per variant and each one's p50 ratio to session 15's.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import time

import torch

from pignav_sdk import Policy
from pignav_sdk.bench import synthetic_frames
from pignav_sdk.precision import InFloat32, bfloat16_copy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="pignav-sim-apt0")
    ap.add_argument("--rounds", type=int, default=2000, help="timed calls per variant (interleaved)")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    torch.set_num_threads(2)
    obs, goal = synthetic_frames(2, 480, 640, seed=1)
    shipped = Policy.from_pretrained(args.model, dtype="bfloat16")
    shipped.step(obs, goal)

    def variant(*, session15_embed: bool, fused_heads: bool) -> Policy:
        pol = Policy(shipped.model, dtype="bfloat16")
        pol.step(obs, goal)
        fast = bfloat16_copy(shipped.model, heads_in_float32=True, embed_in_float32=True)
        if session15_embed:  # the float32 convolution itself
            fast.patch_embed = InFloat32(copy.deepcopy(shipped.model.patch_embed))
        if not fused_heads:  # each head in its own InFloat32 (they still are, for `finish`)
            fast.fused_heads = None
        pol._fast = (pol._fast[0], fast)
        return pol

    policies = {
        "float32": Policy(shipped.model, dtype="float32"),
        "bf16, session 15": variant(session15_embed=True, fused_heads=False),
        "bf16, fused heads": variant(session15_embed=True, fused_heads=True),
        "bf16, + matmul embedding": variant(session15_embed=False, fused_heads=True),
        "bf16, session 16 (shipped)": shipped,
    }
    times: dict[str, list[float]] = {k: [] for k in policies}
    for pol in policies.values():
        for _ in range(50):
            pol.step(obs, goal)
    for _ in range(args.rounds):
        for name, pol in policies.items():
            t0 = time.perf_counter()
            pol.step(obs, goal)
            times[name].append(time.perf_counter() - t0)
    base = statistics.median(times["bf16, session 15"])
    rows = []
    for name, ts in times.items():
        p50, p10 = statistics.median(ts), sorted(ts)[len(ts) // 10]
        rows.append({"variant": name, "p50_ms": 1e3 * p50, "p10_ms": 1e3 * p10, "p50_over_session15": p50 / base})
        print(f"{name:28s} p50 {1e3 * p50:6.3f} ms  p10 {1e3 * p10:6.3f} ms  x{p50 / base:.3f} of session 15's")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"model": args.model, "rounds": args.rounds, "frame": [480, 640], "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
