"""Training speed of the bundled architecture on this CPU: `pignav train`'s optimizer step (batch 64, version 5's
recipe shape: init pignav-sim-apt0, goals up to 16 frames ahead, augmentation on) with bfloat16 autocast off and
on, interleaved step by step so that machine load hits both alike. Medians after 3 warm-up steps each.

    python docs/benchmarks/s20/train_speed.py [--data DIR] [--steps 30] [--json OUT] [--profile]

Also reports the process's user and system CPU seconds over the timed steps, and with ``--profile`` prints the
top operators of a torch.profiler run over 5 more float32 steps.

DIR: a GNM-layout folder (default: the frames docs/benchmarks/s20/run.sh generates).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

import numpy as np
import torch

from pignav_sdk.bench import machine_info
from pignav_sdk.train.trainer import TrainConfig, Trainer


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", default="/tmp/pignav-frames-s0-seed9")
    p.add_argument("--steps", type=int, default=30, help="timed steps per mode (after 3 warm-up steps)")
    p.add_argument("--json", default=None)
    p.add_argument("--profile", action="store_true", help="also profile 5 float32 steps (top operators)")
    args = p.parse_args()
    torch.set_num_threads(2)
    trainers = {}
    with tempfile.TemporaryDirectory() as d:
        for mode in ("off", "on"):
            cfg = TrainConfig(data=[args.data], out=f"{d}/{mode}", epochs=1, steps_per_epoch=10_000, batch_size=64,
                              init="pignav-sim-apt0", max_goal_frames=16, val_fraction=0.0, bf16=mode, seed=1)
            trainers[mode] = Trainer(cfg, progress=False)
        times: dict[str, list[float]] = {"off": [], "on": []}
        batch_ms: list[float] = []
        cpu = {"user_s": 0.0, "system_s": 0.0}

        def step(tr, i):
            idx = np.random.default_rng([1, i]).permutation(len(tr.train_set))[:64]
            t0 = time.perf_counter()
            batch = tr.train_set.batch(idx, np.random.default_rng([2, i]), augment=True)
            t1 = time.perf_counter()
            tr.train_step(batch)
            return t1 - t0, time.perf_counter() - t1

        for i in range(args.steps + 3):
            for mode, tr in trainers.items():
                c0 = os.times()
                assemble, optimize = step(tr, i)
                c1 = os.times()
                if i >= 3:
                    times[mode].append(optimize)
                    batch_ms.append(1000 * assemble)
                    cpu["user_s"] += c1.user - c0.user
                    cpu["system_s"] += c1.system - c0.system
        if args.profile:
            from torch.profiler import ProfilerActivity, profile

            with profile(activities=[ProfilerActivity.CPU]) as prof:
                for i in range(5):
                    step(trainers["off"], 1000 + i)
            print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=15))
    result = {"machine": machine_info(), "batch_size": 64, "steps": args.steps,
              "batch_ms_p50": statistics.median(batch_ms), "cpu_seconds": cpu}
    for mode, ts in times.items():
        step = statistics.median(ts)
        per_sample = (step + result["batch_ms_p50"] / 1000) / 64
        result[f"bf16_{mode}"] = {"step_ms_p50": 1000 * step, "samples_per_s": 1 / per_sample}
    on, off = result["bf16_on"], result["bf16_off"]
    print(f"batch assembly p50 {result['batch_ms_p50']:.0f} ms; optimizer step p50: float32 "
          f"{off['step_ms_p50']:.0f} ms "
          f"({off['samples_per_s']:.0f} samples/s), bf16 autocast {on['step_ms_p50']:.0f} ms ({on['samples_per_s']:.0f}"
          f" samples/s): bf16 {off['step_ms_p50'] / on['step_ms_p50']:.2f}x float32's speed "
          f"(native bf16: {result['machine']['native_bfloat16']}); CPU time over the timed steps: user "
          f"{cpu['user_s']:.0f} s, system {cpu['system_s']:.1f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
        print("wrote", args.json)


if __name__ == "__main__":
    main()
