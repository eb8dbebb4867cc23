#!/usr/bin/env bash
# Session 16: the bfloat16 copy's float32 parts (FusedHeads, Float32PatchEmbed, block 0 float32 for small
# models), measured on the bundled checkpoint (version 5). Idle machine only (2 cores). About 15 min.
#   bash docs/benchmarks/s16/run.sh            # writes the JSONs next to this script
set -euo pipefail
OUT=${OUT:-docs/benchmarks/s16}
mkdir -p "$OUT"
# 1. which parts in float32: waypoint deviation on 48 + 96 + 96 simulator frame pairs (makes the frames if missing)
python docs/benchmarks/s16/bf16_variants.py --json "$OUT/bf16_variants.json"
# 2. step time, variants interleaved call by call: the bundled checkpoint, then ViT-B/16 (random weights)
python docs/benchmarks/s16/step_ab.py --model pignav-sim-apt0 --rounds 2000 --json "$OUT/step_ab_apt0.json"
python docs/benchmarks/s16/step_ab.py --model pignav-sim-apt0 --batch 64 --rounds 60 --json "$OUT/step_ab_apt0_b64.json"
python docs/benchmarks/s16/step_ab.py --model base --rounds 40 --json "$OUT/step_ab_base.json"
# 3. session 9's bundled rows (pignav bench, bf16 and int8, the benchmark's 48 pairs for the deviation)
OUT="$OUT" bash docs/benchmarks/s15/run.sh
