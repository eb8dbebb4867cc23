#!/usr/bin/env bash
# Session 9's measurements (docs/benchmarks.md, "Session 9"). Run on an idle machine: nothing else may use the
# CPU (2 cores; OpenMP barriers make any background job ruin the timings). About 6 minutes.
#   bash docs/benchmarks/s9/run.sh            # writes the JSONs next to this script
# FRAMES: simulator frames for the trained checkpoint's deviation (48 trajectories of the demo apartment,
# datagen seed 9, not the training data's seed); generated here when the folder does not exist.
set -euo pipefail
OUT=${OUT:-docs/benchmarks/s9}
FRAMES=${FRAMES:-/tmp/pignav-frames-s0-seed9}
mkdir -p "$OUT"
[ -d "$FRAMES" ] || pignav-demo datagen --scene 0 --trajectories 48 --seed 9 --no-npy --quiet --out "$FRAMES"
for r in 1 2 3; do  # three runs each: the speed-up moves by a few % from run to run on this shared host
  pignav bench --size base --dtype int8 --threads 2 --seconds 20 --json "$OUT/base-int8-t2-r$r.json"
  pignav bench --size base --dtype bfloat16 --threads 2 --seconds 20 --json "$OUT/base-bfloat16-t2-r$r.json"
done
for dtype in bfloat16 int8; do
  pignav bench --size pignav-sim-apt0 --dtype $dtype --threads 2 --batch 64 --frames "$FRAMES" --pairs 48 \
    --json "$OUT/bundled-v4-$dtype-t2-b64.json"
done
pignav bench --size base --dtype int8 --threads 2 --seconds 5 --no-reference --profile --json "$OUT/profile-base-int8-t2.json"
pignav bench --table "$OUT"/base-*-r*.json "$OUT"/bundled-v4-*-t2-b64.json
