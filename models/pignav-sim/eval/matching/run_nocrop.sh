#!/usr/bin/env bash
# Session 30: run_arch.sh's early-fusion run without the training crops (--max-crop 0: colour jitter only), so
# nothing but the turn shifts one view against the other. Run from the repository root; about 9 min.
set -euo pipefail
HERE=models/pignav-sim/eval/matching
RUN=runs/rot20_nocrop
[ -f $RUN/done ] || { rm -rf $RUN; pignav train --data data/rot20 --out $RUN --size tiny --image-size 64 --patch-size 8 \
  --depth 4 --fusion early --epochs 1 --steps-per-epoch 500 --batch-size 64 --lr 3e-4 --warmup-steps 100 \
  --max-goal-frames 8 --max-crop 0 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --save-every 250 --seed 305 && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log_nocrop.jsonl
python $HERE/yaw_error.py $RUN/last data/rot_unseen $HERE/yaw_random_nocrop.json
