#!/usr/bin/env bash
# Session 30: the turns in place beside the navigation data. The twenty-scene navigation run (runs/zs_20long/last,
# session 30's continuation of session 29's twenty-scene run) trained on in-view recoveries and drives of scenes 1-20
# plus the turns in place of the same scenes (data/rot20, about half the frames), 2 x 1000 steps, session 28's loss.
# Checks after each 1000 steps: yaw between two views of a spot in unseen scenes (yaw_error.py), steering agreement
# in training scene 5 and unseen scene 1000 (the in_view columns). Needs run.sh's data and the long run's checkpoint.
# Run from the repository root; about 35 min on the 2-core AMD; stages skip when done.
set -euo pipefail
HERE=models/pignav-sim/eval/matching
RUN=runs/nav_rot20
INIT=${INIT:-runs/zs_20long/last}
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview20 --data data/zs_inview20 --data data/zs_expert20 \
  --data data/rot20 --init $INIT --out $RUN --epochs 2 --steps-per-epoch 1000 --batch-size 64 --lr 3e-4 \
  --warmup-steps 100 --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 304 $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log_mixed.jsonl
for ck in epoch_001 epoch_002; do
  [ -f $HERE/yaw_mixed_$ck.json ] || python $HERE/yaw_error.py $RUN/$ck data/rot_unseen $HERE/yaw_mixed_$ck.json > /dev/null
  for s in 5 1000; do
    [ -f $HERE/diagnose_mixed_${ck}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/$ck --scene $s --n 24 \
      --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_mixed_${ck}_s$s.json > /dev/null
  done
done
