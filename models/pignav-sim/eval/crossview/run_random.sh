#!/usr/bin/env bash
# Session 29's control for run.sh: the same imitation (data, 2 x 1000 steps, loss, seed) from random weights instead of
# the cross-view pre-trained encoder, then the same steering check and benchmark. Run from the repository root after
# run.sh (same data). About 35 min of training and 20 min of evaluation on the 2-core AMD; stages skip when done.
set -euo pipefail
HERE=models/pignav-sim/eval/crossview
RUN=runs/zs_random
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview --data data/zs_inview --data data/zs_expert \
  --size tiny --image-size 64 --patch-size 8 --depth 4 --out $RUN --epochs 2 --steps-per-epoch 1000 --batch-size 64 \
  --lr 3e-4 --warmup-steps 200 --max-goal-frames 16 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 281 $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log_random.jsonl
for ck in epoch_002 epoch_001; do
  for s in 1000 1001 5; do
    [ -f $HERE/diagnose_random_${ck}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/$ck --scene $s --n 24 \
      --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_random_${ck}_s$s.json
  done
done
for s in 1000 1001 1002; do
  [ -f $HERE/eval_random_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model $RUN/last --scene $s --level all \
    --episodes 50 --json $HERE/eval_random_s$s.json --quiet &
done
wait
