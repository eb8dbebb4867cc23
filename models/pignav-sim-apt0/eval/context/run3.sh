#!/usr/bin/env bash
# Session 13: run.sh's recipe (runs/ctx1) again on session 13's context model, which also sees, per context
# frame, how much it differs from the observation and from black (`motion_embed`; history before an episode's
# first frame is black, so "the last move was blocked" is not "no history yet"). Same data, steps, seed.
# Run from the repository root after run.sh's data stages; training resumes after a kill.
# About 37 min of training and 10 min of evaluation on 2 cores.
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/context
RESUME=""
[ -f runs/ctx3/last/trainer_state.json ] && RESUME="--resume"
[ -f runs/ctx3/done ] || { pignav train --data data/ctx_neargoal_g --data data/ctx_neargoal_g --data data/ctx_neargoal_g \
  --data data/ctx_neargoal_g --data data/ctx_neargoal_d --data data/ctx_neargoal_d --data data/ctx_onpolicy \
  --data data/ctx_onpolicy --data data/ctx_onpolicy --data data/ctx_collide --data data/ctx_collide \
  --data data/ctx_collide --data data/turn_cl --data data/branch_cl --init "$(bash models/pignav-sim-apt0/eval/version.sh 4)" --context-frames 2 \
  --out runs/ctx3 --epochs 2 --steps-per-epoch 2250 --batch-size 64 --lr 2e-4 --warmup-steps 200 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 500 --seed 71 $RESUME && touch runs/ctx3/done; }
[ -f $HERE/handover_fit_ctx3.json ] || python $HERE/handover_fit.py runs/ctx3/last --split val \
  --json $HERE/handover_fit_ctx3.json
[ -f $HERE/eval_ctx3_s0.json ] || pignav-demo eval --model runs/ctx3/last --level all --episodes 50 \
  --json $HERE/eval_ctx3_s0.json
python -m pignav_demo.diagnose --frozen $HERE/eval_ctx3_s0.json --json $HERE/stuck_eval_ctx3_s0.json
python -m pignav_demo.diagnose --compare models/pignav-sim-apt0/eval/eval_apt0_s0.json $HERE/eval_ctx3_s0.json \
  --json $HERE/compare_v4_ctx3_s0.json
echo run3.sh done
