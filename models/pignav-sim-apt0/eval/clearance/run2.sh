#!/usr/bin/env bash
# Session 10, round 2: the states runs/cl1 (run.sh) drives itself into, relabelled by the clearance-keeping
# expert, added to run.sh's mix; 6000 steps from runs/cl1/last. About 14 min of rollouts, 33 min of training,
# 7 min of evaluation on 2 cores; rerunnable after a kill like run.sh.
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/clearance
CL="--clearance-weight 3 --preferred-clearance 0.3"
[ -f data/onpolicy_cl2/dataset.json ] || pignav-demo onpolicy --model runs/cl1/last --scene 0 --rollouts 700 \
  --handovers 4 --min-steps 2 --max-steps 40 --max-frames 16 --out data/onpolicy_cl2 --workers 2 --seed 121 $CL
RESUME=""
[ -f runs/cl2/last/trainer_state.json ] && RESUME="--resume"
[ -f runs/cl2/done ] || { pignav train --data data/neargoal_g --data data/neargoal_g --data data/neargoal_g \
  --data data/neargoal_g --data data/neargoal_d --data data/neargoal_d --data data/onpolicy_cl2 --data data/onpolicy_cl2 \
  --data data/onpolicy_cl2 --data data/onpolicy_cl --data data/onpolicy_cl --data data/turn_cl --data data/branch_cl \
  --init runs/cl1/last --out runs/cl2 --epochs 2 --steps-per-epoch 3000 --batch-size 64 --lr 2e-4 --warmup-steps 200 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 500 --seed 62 $RESUME && touch runs/cl2/done; }
[ -f $HERE/eval_cl2_s0.json ] || pignav-demo eval --model runs/cl2/last --level all --episodes 50 \
  --json $HERE/eval_cl2_s0.json
