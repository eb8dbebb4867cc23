#!/usr/bin/env bash
# Session 30: the turn-in-place pretext with a larger budget and step: from make_init.py's sine-cosine + unit-type
# initialisation, lr 1e-3 without weight decay (what fits one fixed batch of 64 turns exactly in 150 steps), 3 x 500
# steps; the yaw in unseen scenes after each 500. Needs run.sh's data. Run from the repository root; about 25 min.
set -euo pipefail
HERE=models/pignav-sim/eval/matching
RUN=runs/rot20_lr
INIT=runs/init_sincos_type
[ -f $INIT/model.safetensors ] || python $HERE/make_init.py $INIT --type-scale 1.0
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/rot20 --out $RUN --init $INIT --epochs 3 --steps-per-epoch 500 \
  --batch-size 64 --lr 1e-3 --weight-decay 0 --warmup-steps 100 --max-goal-frames 8 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --save-every 250 --seed 306 $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log_lr.jsonl
for ck in epoch_001 epoch_002 epoch_003; do
  [ -f $HERE/yaw_lr_$ck.json ] || python $HERE/yaw_error.py $RUN/$ck data/rot_unseen $HERE/yaw_lr_$ck.json > /dev/null
done
