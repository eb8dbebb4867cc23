"""Session 16: `Policy.step` time of the bundled checkpoint's bfloat16 copy, session 15's against session 16's,
interleaved call by call in one run (this machine is shared and noisy: only same-run ratios mean much).

    python docs/benchmarks/s16/step_ab.py [--model pignav-sim-apt0] [--rounds 2000] [--json OUT]

Variants (all the same `Policy.step` on two 480 x 640 uint8 frames, preprocessing included):
  float32                      the float32 model itself;
  bf16, session 15             heads each in their own `InFloat32`, the float32 patch-embedding convolution,
                               every block bfloat16;
  bf16, fused heads            `FusedHeads` instead;
  bf16, + matmul embedding     and `Float32PatchEmbed` instead of the convolution;
  bf16, + block 0 float32      and the first encoder block in float32;
  bf16, Policy as shipped      what `Policy(dtype="bfloat16")` builds now: the previous row for models of at most
                               `FLOAT32_FIRST_BLOCK_MAX_GFLOP` per step (the bundled ones), the one before for others.
`--model` takes a bundled name or directory, or a size (tiny / small / base: 224 px, random weights).
With ``--batch B``: `Policy.step_batch` of one observation against B prepared goals instead (map scoring).
Prints p50 / p10 per variant and each one's p50 ratio to session 15's.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import time

import torch

from pignav_sdk import PigNavConfig, Policy
from pignav_sdk.bench import synthetic_frames
from pignav_sdk.config import SIZE_PRESETS
from pignav_sdk.precision import InFloat32, bfloat16_copy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="pignav-sim-apt0")
    ap.add_argument("--rounds", type=int, default=2000, help="timed calls per variant (interleaved)")
    ap.add_argument("--batch", type=int, default=1, help="> 1: step_batch of 1 obs against this many prepared goals")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    torch.set_num_threads(2)
    obs, goal = synthetic_frames(2, 480, 640, seed=1)
    if args.model in SIZE_PRESETS:  # random weights (timing only)
        shipped = Policy.from_config(PigNavConfig(size=args.model), dtype="bfloat16")
    else:
        shipped = Policy.from_pretrained(args.model, dtype="bfloat16")
    shipped.step(obs, goal)

    def variant(*, session15_embed: bool, fused_heads: bool, block0: bool = False) -> Policy:
        pol = Policy(shipped.model, dtype="bfloat16")
        pol.step(obs, goal)
        fast = bfloat16_copy(shipped.model, heads_in_float32=True, embed_in_float32=True,
                             float32_blocks=(0,) if block0 else ())  # fmt: skip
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
        "bf16, + block 0 float32": variant(session15_embed=False, fused_heads=True, block0=True),
        "bf16, Policy as shipped": shipped,
    }
    times: dict[str, list[float]] = {k: [] for k in policies}
    if args.batch > 1:  # one observation against prepared goals, as a topological map scores its nodes
        goals = shipped.prepare(synthetic_frames(args.batch, 480, 640, seed=2))

        def call(pol: Policy) -> None:
            pol.step_batch(obs, goals)
    else:

        def call(pol: Policy) -> None:
            pol.step(obs, goal)

    for pol in policies.values():
        for _ in range(50 if args.batch == 1 else 3):
            call(pol)
    for _ in range(args.rounds):
        for name, pol in policies.items():
            t0 = time.perf_counter()
            call(pol)
            times[name].append(time.perf_counter() - t0)
    base = statistics.median(times["bf16, session 15"])
    rows = []
    for name, ts in times.items():
        p50, p10 = statistics.median(ts), sorted(ts)[len(ts) // 10]
        rows.append({"variant": name, "p50_ms": 1e3 * p50, "p10_ms": 1e3 * p10, "p50_over_session15": p50 / base})
        print(f"{name:28s} p50 {1e3 * p50:6.3f} ms  p10 {1e3 * p10:6.3f} ms  x{p50 / base:.3f} of session 15's")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"model": args.model, "batch": args.batch, "rounds": args.rounds, "frame": [480, 640],
                       "rows": rows, "loadavg": list(os.getloadavg())}, f, indent=1)


if __name__ == "__main__":
    main()
