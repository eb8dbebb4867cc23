#!/usr/bin/env bash
# Session 44: how each distance head reads nearby places of *other* drives it never trained on. A held-out set of
# drives in scene 0 (120 trajectories, session 44's seed 944, cam_rear's options) and its pairs.json, then
# `pignav calibrate --cross` (2,000 pairs, both directions' mean as the map reads them, and forward alone) for
# version 6 and the fine-tunes, into eval/ftv4/cross_val/. The held-out half's calibrated median |error| says how
# well a monotone reading ranks those places. Finished JSONs are kept.
# Run from the repository root:   bash models/pignav-sim-apt0/eval/ftv4/run_cross_val.sh
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/ftv4 D=data/val_apt0_cross
OUT=$HERE/cross_val
mkdir -p $OUT
[ -f $D/dataset.json ] || pignav-demo datagen --scene 0 --trajectories 120 --out $D --seed 944 --camera-hfov 120 \
  --camera-forward -0.35 --camera-height 0.55 --max-length 8 --max-frames 40 --recovery-prob 0.5 \
  --clearance-weight 3 --quiet
[ -f $D/pairs.json ] || pignav-demo pairs $D --quiet
for m in pignav-sim-apt0:v6 runs/ftv4op5b3/last:ftv4op5b3 runs/ftv4op5b3x/last:ftv4op5b3x \
         runs/ftv4op5b3x2/last:ftv4op5b3x2 runs/ftv4op5n/last:ftv4op5n runs/ftv4op5b3x3/last:ftv4op5b3x3; do
  model=${m%%:*} tag=${m##*:}
  [ -e $model ] || [ $model = pignav-sim-apt0 ] || { echo "skip $tag: $model not here"; continue; }
  for dir in both forward; do
    f=$OUT/cross_${tag}_$dir.json
    [ -f $f ] || pignav calibrate $model --data $D --split all --cross --samples 2000 --direction $dir --quiet \
      --json $f > /dev/null
    python3 -c "import json,sys; r=json.load(open(sys.argv[1]))['median_abs_error_m']; print(sys.argv[2], sys.argv[3], r)" $f $tag $dir
  done
done
