#!/usr/bin/env bash
# Session 15: a second on-policy round (DAgger) for the weighted model. Session 12's data are rollouts of version 4;
# the weighted model (wpweights/run.sh wpn) visits other states. Here: the same four on-policy folders made from
# rollouts of wpn (every label from the clearance-keeping expert; data/r2_*), then 3000 steps from wpn on session
# 12's mix plus the new folders at the same multiplicities, with the same per-waypoint weights.
# Usage: bash models/pignav-sim-apt0/eval/round2/run.sh   Resumable: rerun after a kill.
# About 35 min of rollouts, 20-30 min of training, 10 min of open-loop evaluation (150 episodes) on 2 cores.
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/round2
WPN=runs/wp_wpn
[ -f $WPN/done ] || bash models/pignav-sim-apt0/eval/wpweights/run.sh wpn   # also makes session 12's data
bash models/pignav-sim-apt0/eval/context/data_onpolicy.sh $WPN/last r2 230   # data/r2_* (seeds 231-234)
OUT=runs/r2
W="--waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23"
D=""
for p in ctx r2; do
  D="$D --data data/${p}_neargoal_g --data data/${p}_neargoal_g --data data/${p}_neargoal_g --data data/${p}_neargoal_g"
  D="$D --data data/${p}_neargoal_d --data data/${p}_neargoal_d"
  D="$D --data data/${p}_onpolicy --data data/${p}_onpolicy --data data/${p}_onpolicy"
  D="$D --data data/${p}_collide --data data/${p}_collide --data data/${p}_collide"
done
RESUME=""
[ -f $OUT/last/trainer_state.json ] && RESUME="--resume"
[ -f $OUT/done ] || { pignav train $D --data data/turn_cl --data data/branch_cl --init $WPN/last \
  --out $OUT --epochs 1 --steps-per-epoch 3000 --batch-size 64 --lr 2e-4 --warmup-steps 200 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 250 --seed 82 $W $RESUME && touch $OUT/done; }
cp $OUT/log.jsonl $HERE/r2_log.jsonl
[ -f $HERE/eval_r2_s0.json ] || pignav-demo eval --model $OUT/last --level all --episodes 50 \
  --json $HERE/eval_r2_s0.json
python -m pignav_demo.diagnose --frozen $HERE/eval_r2_s0.json --json $HERE/stuck_eval_r2_s0.json
python -m pignav_demo.diagnose --compare models/pignav-sim-apt0/eval/wpweights/eval_wpn_s0.json \
  $HERE/eval_r2_s0.json --json $HERE/compare_wpn_r2_s0.json
echo round2 done
