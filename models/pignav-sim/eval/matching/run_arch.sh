#!/usr/bin/env bash
# Session 30: the turn-in-place pretext from random weights, early fusion (the paper's: one ViT over both images'
# patches) against late fusion ([obs, goal, obs - goal] of each image's own CLS), 500 steps each, identical otherwise
# (tiny ViT, 64 px, patch 8, depth 4; same seed, data, schedule, loss). Can either tell the yaw between two views?
# Needs run.sh's data. Run from the repository root; about 16 min on the 2-core AMD; stages skip when done.
set -euo pipefail
HERE=models/pignav-sim/eval/matching
STEPS=${STEPS:-500}
for fusion in early late; do
  RUN=runs/rot20_$fusion
  [ -f $RUN/done ] || { rm -rf $RUN; pignav train --data data/rot20 --out $RUN --size tiny --image-size 64 --patch-size 8 \
    --depth 4 --fusion $fusion --epochs 1 --steps-per-epoch $STEPS --batch-size 64 --lr 3e-4 --warmup-steps 100 \
    --max-goal-frames 8 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --save-every 250 \
    --seed 305 && touch $RUN/done; }
  cp $RUN/log.jsonl $HERE/log_$fusion.jsonl
  python $HERE/yaw_error.py $RUN/last data/rot_unseen $HERE/yaw_random_$fusion.json
done
