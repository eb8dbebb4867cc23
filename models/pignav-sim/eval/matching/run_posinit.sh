#!/usr/bin/env bash
# Session 30: run_arch.sh's early-fusion run again from random weights whose position embedding starts as MAE's 2-D
# sine-cosine table (make_init.py), without and with image-type embeddings at unit scale; everything else as
# run_arch.sh (same seed, data, schedule, loss). Does a model that knows from the start where each patch is, and
# from which image, learn the yaw between two views? Run from the repository root; about 16 min on the 2-core AMD.
set -euo pipefail
HERE=models/pignav-sim/eval/matching
STEPS=${STEPS:-500}
for variant in sincos sincos_type; do
  RUN=runs/rot20_$variant
  INIT=runs/init_$variant
  TYPE=0; [ $variant = sincos_type ] && TYPE=1.0
  [ -f $INIT/model.safetensors ] || python $HERE/make_init.py $INIT --type-scale $TYPE
  [ -f $RUN/done ] || { rm -rf $RUN; pignav train --data data/rot20 --out $RUN --init $INIT --epochs 1 \
    --steps-per-epoch $STEPS --batch-size 64 --lr 3e-4 --warmup-steps 100 --max-goal-frames 8 \
    --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --save-every 250 --seed 305 \
    && touch $RUN/done; }
  cp $RUN/log.jsonl $HERE/log_$variant.jsonl
  python $HERE/yaw_error.py $RUN/last data/rot_unseen $HERE/yaw_random_$variant.json
done
