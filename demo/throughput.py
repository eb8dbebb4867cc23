"""Measure datagen and eval throughput: ``python -m pignav_demo.throughput [--repeats 3] [--json OUT]``.

* datagen: frames per second of :func:`~pignav_demo.datagen.generate_dataset` (render + expert + JPEG + npy
  writing), one worker, scene 0, 96 px, 4 trajectories per repeat;
* eval: policy steps per second of the benchmark loop with the oracle and the random policy (render +
  policy + collision-checked move), scene 0, 96 px; with ``--sdk`` also a random-init tiny
  ``pignav_sdk.Policy``.

Prints the median over ``--repeats`` runs (each number is reproducible with this command on the same machine).
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np


def _datagen_fps(seed: int) -> float:
    from .datagen import DatagenConfig, generate_dataset

    with tempfile.TemporaryDirectory() as d:
        cfg = DatagenConfig(scenes=[0], trajectories=4, out=str(Path(d) / "ds"), image_size=96, seed=seed)
        t = time.perf_counter()
        meta = generate_dataset(cfg, progress=False)
        return meta["num_frames"] / (time.perf_counter() - t)


def _eval_sps(world, policy, seed: int) -> float:
    from .benchmark import EpisodeRunner, sample_episodes
    from .expert import Planner

    planner = Planner(world.grid)
    runner = EpisodeRunner(world, policy, planner=planner, max_steps=40)
    steps, t = 0, time.perf_counter()
    for ep in sample_episodes(planner, 0, "medium", 3, seed=seed):
        steps += runner.run(ep).steps
    return steps / (time.perf_counter() - t)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs per measurement; the median is reported")
    ap.add_argument("--sdk", action="store_true", help="also time a random-init tiny pignav_sdk.Policy")
    ap.add_argument("--json", default=None, help="write the numbers to this JSON file")
    args = ap.parse_args(argv)
    from .benchmark import OraclePolicy, RandomPolicy
    from .robot import World

    res: dict = {"machine": f"{platform.processor() or platform.machine()}, {__import__('os').cpu_count()} cpus"}
    res["datagen_frames_per_s"] = float(np.median([_datagen_fps(s) for s in range(args.repeats)]))
    with World(0, image_size=96) as world:
        t = time.perf_counter()
        for _ in range(50):
            world.render()
        res["render_96px_fps"] = 50 / (time.perf_counter() - t)
        res["eval_oracle_steps_per_s"] = float(np.median([_eval_sps(world, OraclePolicy(), s)
                                                          for s in range(args.repeats)]))
        res["eval_random_steps_per_s"] = float(np.median([_eval_sps(world, RandomPolicy(), s)
                                                          for s in range(args.repeats)]))
        if args.sdk:
            from pignav_sdk import PigNavConfig, Policy

            pol = Policy.from_config(PigNavConfig(size="tiny", image_size=96), seed=0)
            res["eval_sdk_tiny_steps_per_s"] = float(np.median([_eval_sps(world, pol, s)
                                                                for s in range(args.repeats)]))
    for k, v in res.items():
        print(f"{k:28s} {v:.1f}" if isinstance(v, float) else f"{k:28s} {v}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
