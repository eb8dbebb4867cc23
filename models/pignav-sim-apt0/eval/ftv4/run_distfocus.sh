#!/usr/bin/env bash
# Session 42: a short fine-tune of ftv4op5n (runs/ftv4op5n/last) that leans on the distance head, the map's
# measuring stick: its own data mix (run_onpolicy.sh's MIX, rounds 1-5, with the look-alike negatives), 750 steps at
# lr 3e-5 with the distance term weighted 1.0 (the line's 0.2), every other option as recipe.sh's finetune. Then the
# checks that decide whether the map can use it: the policy alone (seed 0), near-goal calibration, map scores at hard
# and the map at medium, into eval/ftv4/checks_TAG/. Resumable (training goes on from its last checkpoint; finished
# JSONs are kept).   Run from the repository root:   bash models/pignav-sim-apt0/eval/ftv4/run_distfocus.sh
# Also session 42: TAG=ftv4op5b DW=0.2 LR=1e-4 TRAIN="--backward-prob 0.25": the line's loss, with a quarter of the
# plain samples read backward (observation and goal swapped, the distance the only target), as maps and the
# navigator read pairs; then also `pignav calibrate --direction both` on its data (the backward reading).
# Session 43: TAG=ftv4op5b3 DW=0.2 LR=1e-4 STEPS=3000 TRAIN="--backward-prob 0.35" (the same over 3000 steps), and
# run_nearneg.sh (from ftv4op5b3, negatives from 1 m). Later options in TRAIN override the ones above.
# Session 44: run_cross.sh (from ftv4op5b3, with cross-drive pairs); CHECKS picks the checks and their order.
set -euo pipefail
source models/pignav-sim-apt0/eval/ftv4/recipe.sh   # HERE, C, t, rep, MIX
MODEL=${MODEL:-runs/ftv4op5n/last}
TAG=${TAG:-ftv4op5d}
DW=${DW:-1.0}         # distance loss weight
STEPS=${STEPS:-750}
LR=${LR:-3e-5}
TRAIN=${TRAIN:-}      # more pignav train options
run=runs/$TAG D=$HERE/checks_$TAG
mkdir -p $D
ops() { rep "$1"_collide 3; rep "$1"_onpolicy 3; rep "$1"_neargoal 2; }
OPS=""
for e in data/op_ftv4op5n data/op_ftv4op data/op_ftv4op2 data/op_ftv4op3 data/op_ftv4op4; do OPS="$OPS $(ops $e)"; done
resume=""; [ -f $run/last/trainer_state.json ] && resume="--resume"
t "train $run"
[ -f $run/done ] || { pignav train $MIX $OPS --init $MODEL --out $run --max-steps $STEPS --epochs 1 \
  --steps-per-epoch $STEPS --batch-size 64 --lr $LR --warmup-steps 50 --max-goal-frames 16 \
  --loss-weights "{\"distance\":$DW,\"global_path\":0.2,\"relative_pose\":1.0}" \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --pose-weights 1,2,25,25 \
  --negative-prob 0.2 --negative-min-distance 3 --negative-max-distance 8 \
  --save-every 250 --seed 421 $TRAIN $resume && touch $run/done; }
cp $run/log.jsonl $HERE/log_$TAG.jsonl
M=$run/last
# CHECKS: which checks, in this order (default all, as sessions 42-43 ran them)
for check in ${CHECKS:-near-goal calibrate eval map-scores routes topomap}; do case $check in
near-goal) t near-goal; [ -f $D/near_goal_hard_s0.json ] || python -m pignav_demo.diagnose --model $M --near-goal 50 --level hard --json $D/near_goal_hard_s0.json ;;
calibrate) t calibrate; for dir in forward backward both; do [ -f $D/cal_camrear_$dir.json ] || pignav calibrate $M --data data/cam_rear \
  --samples 2000 --direction $dir --quiet --json $D/cal_camrear_$dir.json; done ;;
eval) t eval; [ -f $HERE/eval_${TAG}_s0.json ] || pignav-demo eval --model $M --scene 0 --level all --episodes 50 --json $HERE/eval_${TAG}_s0.json ;;
map-scores) t map-scores; [ -f $D/map_scores_hard_s0.json ] || python -m pignav_demo.diagnose --model $M --map-scores 50 --level hard --json $D/map_scores_hard_s0.json ;;
routes) t routes; [ -f $D/routes_hard_s0.json ] || python -m pignav_demo.diagnose --model $M --routes 50 --level hard --json $D/routes_hard_s0.json ;;
topomap) t topomap; [ -f $D/topomap_medium_s0.json ] || pignav-demo eval --model $M --scene 0 --level medium --episodes 50 --mode topomap --json $D/topomap_medium_s0.json ;;
*) echo "unknown check $check (near-goal calibrate eval map-scores routes topomap)" >&2; exit 2 ;;
esac; done
t DONE
