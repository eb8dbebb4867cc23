"""Session 17: int8 `step_batch` with one activation scale per sample (this session) against one per tensor
(sessions 8-16, whose batch-wide scale made a pair's outputs depend on the other pairs in the call).

    python docs/benchmarks/s17/int8_batch.py [--model pignav-sim-apt0] [--frames DIR] [--rounds 40] [--json OUT]
    python docs/benchmarks/s17/int8_batch.py --size base --batch 8 --rounds 10 [--json OUT]   # ViT-B, timing only

1. Deviation from float32 of one `step_batch` over the frame pairs under DIR (default: the benchmark's 48
   simulator pairs, /tmp/pignav-frames-s0-seed9, made by `pignav bench --frames` / s16/bf16_variants.py), for
   both scale rules, and how far each pair moves when it is scored alone instead (`step`).
2. Time of one `step_batch` of one observation against 64 (`--batch`) prepared goals, the two rules interleaved call by
   call (this machine is shared and noisy: only the same-run ratio means much).
The per-tensor rule is the old `Int8Linear.forward` / `add_to`, restored by monkeypatching for the comparison.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from contextlib import contextmanager, nullcontext

import numpy as np
import torch

from pignav_sdk import PigNavConfig, Policy
from pignav_sdk.bench import deviation, load_frame_pairs, synthetic_frames
from pignav_sdk.precision import Int8Linear, quantize_uint8


def _per_tensor_forward(self, x):
    qx, scale, zero_point = quantize_uint8(x)
    return torch.ops.onednn.qlinear_pointwise(
        qx, scale, zero_point, self.packed, self.weight_scale, self.weight_zero_point,
        self.bias, 1.0, 0, self.out_dtype, self.post_op, [], self.algorithm)


def _per_tensor_add_to(self, x, other):
    qx, scale, zero_point = quantize_uint8(x)
    other = other.float().contiguous()
    return torch.ops.onednn.qlinear_pointwise.binary(
        qx, scale, zero_point, self.packed, self.weight_scale, self.weight_zero_point, other,
        self.bias, 1.0, 0, torch.float32, 1.0, 0, "add", 1.0, "none", [], "")


@contextmanager
def per_tensor():
    saved = Int8Linear.forward, Int8Linear.add_to
    Int8Linear.forward, Int8Linear.add_to = _per_tensor_forward, _per_tensor_add_to
    try:
        yield
    finally:
        Int8Linear.forward, Int8Linear.add_to = saved


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="pignav-sim-apt0")
    ap.add_argument("--frames", default="/tmp/pignav-frames-s0-seed9")
    ap.add_argument("--pairs", type=int, default=48)
    ap.add_argument("--rounds", type=int, default=40, help="timed calls per rule (interleaved)")
    ap.add_argument("--batch", type=int, default=64, help="prepared goals per timed call (default 64)")
    ap.add_argument("--size", default=None, help="time this size preset instead (tiny / small / base, 224 px, "
                                                 "random weights; no deviation part)")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    torch.set_num_threads(2)
    if args.size:
        q = Policy.from_config(PigNavConfig(size=args.size), dtype="int8")
        res = {"model": f"{args.size} (random weights)"}
    else:
        res = deviations(args, Policy.from_pretrained(args.model))
        q = Policy(Policy.from_pretrained(args.model).model, dtype="int8")
    timing(q, args, res)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
            f.write("\n")


def deviations(args, ref: Policy) -> dict:
    q = Policy(ref.model, dtype="int8")
    obs, goals = load_frame_pairs(args.frames, args.pairs)
    f32 = ref.step_batch(obs, goals)
    singles = [q.step(o, g) for o, g in zip(obs, goals, strict=True)]  # one sample: the same under both rules
    res = {"model": args.model, "frames": args.frames, "pairs": len(obs)}
    wp_single = np.stack([s.waypoints for s in singles])
    for name, ctx in (("per_sample", nullcontext), ("per_tensor", per_tensor)):
        with ctx():
            out = q.step_batch(obs, goals)
        d = deviation(f32, out)
        res[name] = {"waypoints_cm_max": round(d["waypoints_cm_max"], 3),
                     "waypoints_cm_mean": round(d["waypoints_cm_mean"], 3),
                     "distance_m_max": round(d["distance_m_max"], 4),
                     "batch_vs_alone_cm_max": round(100 * float(np.abs(out.waypoints[..., :2] - wp_single[..., :2])
                                                                .max()), 4)}
        print(f"{name:10s} one step_batch of {len(obs)}: waypoints max {res[name]['waypoints_cm_max']} cm from "
              f"float32; each pair scored alone moves by up to {res[name]['batch_vs_alone_cm_max']} cm")
    return res


def timing(q: Policy, args, res: dict) -> None:
    """1 observation against `args.batch` prepared goals, the two rules interleaved call by call."""
    o, gs = synthetic_frames(1, 480, 640, seed=1)[0], q.prepare(synthetic_frames(args.batch, 480, 640, seed=2))
    times = {"per_sample": [], "per_tensor": []}
    for _ in range(3):
        q.step_batch(o, gs)
        with per_tensor():
            q.step_batch(o, gs)
    for _ in range(args.rounds):
        t = time.perf_counter()
        q.step_batch(o, gs)
        times["per_sample"].append(time.perf_counter() - t)
        with per_tensor():
            t = time.perf_counter()
            q.step_batch(o, gs)
            times["per_tensor"].append(time.perf_counter() - t)
    p50 = {k: 1e3 * statistics.median(v) for k, v in times.items()}
    res["batch"] = args.batch
    res["prepared_p50_ms"] = {k: round(v, 2) for k, v in p50.items()}
    res["ratio_per_sample_over_per_tensor"] = round(p50["per_sample"] / p50["per_tensor"], 3)
    res["load_average_1min"] = float(open("/proc/loadavg").read().split()[0])
    print(f"{args.batch} prepared goals, p50: per sample {p50['per_sample']:.2f} ms, per tensor "
          f"{p50['per_tensor']:.2f} ms (ratio {res['ratio_per_sample_over_per_tensor']}); load "
          f"{res['load_average_1min']}")


if __name__ == "__main__":
    main()
