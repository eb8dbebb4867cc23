#!/usr/bin/env bash
# Session 14: does weighting the near waypoints up in the waypoints loss (--waypoint-weights, 1 + 30/k^2) make the
# policy steer better in closed loop? The robot drives 0.25 m per step (waypoint 1), but in the paper's sum an
# angular error costs about k^2 more at waypoint k, so the loss hardly trains the waypoint that is driven.
# Usage: bash run.sh wp   (weighted; 3000 steps from version 4 on session 13's scene-0 data, without context)
#        bash run.sh ctl  (the same run with all weights 1: the control)
#        bash run.sh wpn  (weights of the same shape summing to 10: the waypoints term's share unchanged)
# Resumable: rerun after a kill. About 20-30 min of training on 2 cores, then open loop, 150 episodes (10 min) and,
# for wp / wpn, 50 hard episodes through the map stack (13 min). It starts from version 4 (taken from git at
# commit 609726d, so a later bundle does not change it) and makes session 12's scene-0 data where it is missing
# (rollouts of version 4, every label from the clearance-keeping expert; about 50 min: docs/training.md,
# "Session 12"; this session reused session 12's folders, made by the same commands at commit 83b26d4).
set -euo pipefail
TAG=${1:?usage: run.sh wp|ctl|wpn}
HERE=models/pignav-sim-apt0/eval/wpweights
V4=$(bash models/pignav-sim-apt0/eval/version.sh 4)
bash models/pignav-sim-apt0/eval/context/data_onpolicy.sh $V4   # data/turn_cl, branch_cl, ctx_* (if missing)
OUT=runs/wp_$TAG
W=""
[ "$TAG" = wp ] && W="--waypoint-weights 31,8.5,4.33,2.88,2.2,1.83,1.61,1.47,1.37,1.3"
# wpn: the same shape scaled to sum to 10, so the waypoints term keeps its share against the other heads
[ "$TAG" = wpn ] && W="--waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23"
RESUME=""
[ -f $OUT/last/trainer_state.json ] && RESUME="--resume"
[ -f $OUT/done ] || { pignav train --data data/ctx_neargoal_g --data data/ctx_neargoal_g --data data/ctx_neargoal_g \
  --data data/ctx_neargoal_g --data data/ctx_neargoal_d --data data/ctx_neargoal_d --data data/ctx_onpolicy \
  --data data/ctx_onpolicy --data data/ctx_onpolicy --data data/ctx_collide --data data/ctx_collide \
  --data data/ctx_collide --data data/turn_cl --data data/branch_cl --init $V4 \
  --out $OUT --epochs 1 --steps-per-epoch 3000 --batch-size 64 --lr 2e-4 --warmup-steps 200 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 250 --seed 81 $W $RESUME && touch $OUT/done; }
cp $OUT/log.jsonl $HERE/${TAG}_log.jsonl
[ -f $HERE/diagnose_$TAG.json ] || python -m pignav_demo.diagnose --model $OUT/last --goal-range 1.5 4 \
  --json $HERE/diagnose_$TAG.json
[ -f $HERE/eval_${TAG}_s0.json ] || pignav-demo eval --model $OUT/last --level all --episodes 50 \
  --json $HERE/eval_${TAG}_s0.json
python -m pignav_demo.diagnose --frozen $HERE/eval_${TAG}_s0.json --json $HERE/stuck_eval_${TAG}_s0.json
python -m pignav_demo.diagnose --compare models/pignav-sim-apt0/eval/eval_apt0_s0.json $HERE/eval_${TAG}_s0.json \
  --json $HERE/compare_v4_${TAG}_s0.json
# through the navigation stack (the demo's default): the map uses the distance head to localise
[ "$TAG" = ctl ] || [ -f $HERE/topomap_hard_${TAG}_s0.json ] || pignav-demo eval --model $OUT/last --scene 0 \
  --level hard --episodes 50 --mode topomap --json $HERE/topomap_hard_${TAG}_s0.json
echo run.sh $TAG done
