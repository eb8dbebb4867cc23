#!/usr/bin/env bash
# Session 43 (bash models/pignav-sim-apt0/eval/ftv4/run_nearneg.sh, from the repository root): does a near lower bound (look-alike negatives from 1 m instead of 3 m) fix b3's placement?
# ftv4op5b3 + 750 steps of run_distfocus.sh's mix and loss, --negative-min-distance 1, backward 0.35; then map scores.
set -euo pipefail
cd /work/main
source models/pignav-sim-apt0/eval/ftv4/recipe.sh   # HERE, C, t, rep, MIX
run=runs/ftv4op5b3n1 D=$HERE/checks_ftv4op5b3n1
mkdir -p $D
ops() { rep "$1"_collide 3; rep "$1"_onpolicy 3; rep "$1"_neargoal 2; }
OPS=""
for e in data/op_ftv4op5n data/op_ftv4op data/op_ftv4op2 data/op_ftv4op3 data/op_ftv4op4; do OPS="$OPS $(ops $e)"; done
resume=""; [ -f $run/last/trainer_state.json ] && resume="--resume"
t "train $run"
[ -f $run/done ] || { pignav train $MIX $OPS --init runs/ftv4op5b3/last --out $run --max-steps 750 --epochs 1 \
  --steps-per-epoch 750 --batch-size 64 --lr 1e-4 --warmup-steps 50 --max-goal-frames 16 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --pose-weights 1,2,25,25 \
  --negative-prob 0.2 --negative-min-distance 1 --negative-max-distance 8 --backward-prob 0.35 \
  --save-every 250 --seed 431 $resume && touch $run/done; }
cp $run/log.jsonl $HERE/log_ftv4op5b3n1.jsonl
t map-scores; [ -f $D/map_scores_hard_s0.json ] || python -m pignav_demo.diagnose --model $run/last --map-scores 50 --level hard --json $D/map_scores_hard_s0.json
t DONE
