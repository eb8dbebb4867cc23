#!/usr/bin/env bash
# Session 22: the bundled checkpoint's rows re-measured on version 6 of pignav-sim-apt0 (docs/benchmarks.md,
# "Session 22"): bf16 and int8 against float32 on simulator frame pairs rendered through the camera version 6 was
# trained through (120 deg, 0.35 m behind the centre: the frames it sees), one step per pair and one batch; the
# benchmark's 48 pairs (scene 0, datagen seed 9) and two held-out sets of 96 (seeds 21, 33), as session 16
# measured version 5. Idle machine only (2 cores; here a CPU without AMX, so bf16 is not the fast path). ~12 min.
#   bash docs/benchmarks/s22/run.sh            # writes the JSONs next to this script
set -euo pipefail
OUT=${OUT:-docs/benchmarks/s22}
CAM="--camera-hfov 120 --camera-forward -0.35"
mkdir -p "$OUT"
for set in ${SETS:-9:48 21:96 33:96}; do   # seed:pairs; SETS=9:48 for the benchmark's set alone (~4 min)
  seed=${set%:*}; pairs=${set#*:}
  F=/tmp/pignav-frames-rear-s0-seed$seed
  [ -f "$F/dataset.json" ] || { rm -rf "$F"; pignav-demo datagen --scene 0 --trajectories "$pairs" --seed "$seed" \
    --no-npy --quiet $CAM --out "$F"; }
  for dtype in bfloat16 int8; do
    J="$OUT/bundled-v6-$dtype-seed$seed.json"
    [ -f "$J" ] || pignav bench --size pignav-sim-apt0 --dtype $dtype --threads 2 --seconds 5 --batch 64 \
      --frames "$F" --pairs "$pairs" --json "$J"
  done
done
pignav bench --table "$OUT"/bundled-v6-*.json
