#!/usr/bin/env bash
# Session 15: the bundled checkpoint's rows of session 9's table (docs/benchmarks.md) re-measured on version 5
# (bf16 and int8 on the same 48 simulator frame pairs, datagen seed 9). Idle machine only (2 cores). About 2 min.
#   bash docs/benchmarks/s15/run.sh            # writes the JSONs next to this script
set -euo pipefail
OUT=${OUT:-docs/benchmarks/s15}
FRAMES=${FRAMES:-/tmp/pignav-frames-s0-seed9}
mkdir -p "$OUT"
[ -d "$FRAMES" ] || pignav-demo datagen --scene 0 --trajectories 48 --seed 9 --no-npy --quiet --out "$FRAMES"
for dtype in bfloat16 int8; do
  pignav bench --size pignav-sim-apt0 --dtype $dtype --threads 2 --batch 64 --frames "$FRAMES" --pairs 48 \
    --json "$OUT/bundled-v5-$dtype-t2-b64.json"
done
pignav bench --table "$OUT"/bundled-v5-*-t2-b64.json
