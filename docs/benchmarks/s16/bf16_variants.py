"""Session 16: which parts of the bundled checkpoint to keep in float32 in `Policy(dtype="bfloat16")`.

    python docs/benchmarks/s16/bf16_variants.py [--json OUT]

Each variant is made the way the SDK makes its copy: the chosen parts of the float32 model are wrapped in
`InFloat32` and `bfloat16_copy` (heads and patch embedding float32, as `Policy` asks) leaves them alone; "block 0
float32" is what `Policy(dtype="bfloat16")` builds for the bundled checkpoints' single steps since session 16
(every variant but the first two with session 16's `Float32PatchEmbed` and `FusedHeads`; the first is session
15's copy: the embedding's float32 convolution, each head on its own; the second that copy with block 0 float32).
All pairs of a set go through one call of the copy (the function of a single step: variants built without
`ByBatchSize`). The waypoints' deviation from float32 is measured on three sets of simulator frame pairs:
session 9's 48 pairs (scene 0, datagen seed 9, the benchmark's set) and two held-out sets of 96 (scene 0, seeds
21 and 33), made here when missing (about 80 s each).
Deviation only; step times are measured by `docs/benchmarks/s16/run.sh`.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import subprocess

import torch

from pignav_sdk import Policy
from pignav_sdk.bench import deviation, load_frame_pairs
from pignav_sdk.precision import InFloat32, bfloat16_copy

SETS = (("/tmp/pignav-frames-s0-seed9", 9, 48), ("/tmp/pignav-frames-s0-seed21", 21, 96),
        ("/tmp/pignav-frames-s0-seed33", 33, 96))


def block0(m) -> None:
    m.blocks[0] = InFloat32(m.blocks[0])


def variants(depth: int):
    def attention(blocks):
        def put(m):
            for j in blocks:
                m.blocks[j].attn = InFloat32(m.blocks[j].attn)

        return put

    def block(blocks):
        def put(m):
            for j in blocks:
                m.blocks[j] = InFloat32(m.blocks[j])

        return put

    yield "every block bfloat16", lambda m: None
    yield "attention float32, every block", attention(range(depth))
    yield "attention float32, block 0", attention([0])
    yield "attention float32, blocks 0-1", attention([0, 1])
    def mlp(blocks):
        def put(m):
            for j in blocks:
                m.blocks[j].mlp = InFloat32(m.blocks[j].mlp)

        return put

    yield "MLP float32, block 0", mlp([0])
    yield "block 0 float32 (session 16's Policy)", block([0])
    yield "blocks 0-1 float32", block([0, 1])
    yield "blocks 0 and last float32", block([0, depth - 1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="pignav-sim-apt0")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    torch.set_num_threads(2)
    ref = Policy.from_pretrained(args.model, dtype="float32")
    sets = []
    for path, seed, n in SETS:
        if not os.path.isdir(path):
            subprocess.run(["pignav-demo", "datagen", "--scene", "0", "--trajectories", str(n), "--seed", str(seed),
                            "--no-npy", "--quiet", "--out", path], check=True)  # fmt: skip
        obs, goals = load_frame_pairs(path, n)
        sets.append((f"seed {seed} ({n} pairs)", obs, goals, ref.step_batch(obs, goals)))
    rows = []
    all_variants = list(variants(len(ref.model.blocks)))
    session15 = [("session 15's copy", all_variants[0][1]), ("session 15's copy, block 0 float32", block0)]
    for label, change in [*session15, *all_variants]:
        model = copy.deepcopy(ref.model)
        change(model)
        fast = bfloat16_copy(model, heads_in_float32=True, embed_in_float32=True)
        if label.startswith("session 15"):  # the float32 embedding as the convolution itself, heads one by one
            fast.patch_embed, fast.fused_heads = InFloat32(copy.deepcopy(ref.model.patch_embed)), None
        pol = Policy(ref.model, dtype="bfloat16")
        pol.step_batch(sets[0][1][:1], sets[0][2][:1])  # builds the copy; replace it by this variant's
        pol._fast = (pol._fast[0], fast)
        row = {"variant": label}
        for name, obs, goals, base in sets:
            row[name] = d = deviation(base, pol.step_batch(obs, goals))
            print(f"{label:38s} {name:18s} waypoints max {d['waypoints_cm_max']:.3f} cm, "
                  f"mean {d['waypoints_cm_mean']:.4f} cm; distance max {d['distance_m_max']:.4f} m",
                  flush=True)  # fmt: skip
        rows.append(row)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"model": args.model, "sets": [s[:3] for s in SETS], "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
