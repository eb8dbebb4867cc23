#!/usr/bin/env bash
# Session 12: version 4 given two frames of context (its own last two frames; docs/training.md "Context
# frames"), fine-tuned on version 4's recipe with every label by the clearance-keeping expert, plus hand-overs
# at version 4's blocked moves. The on-policy drives carry the two frames the robot saw before each hand-over
# (--context-prefix 2), so the model sees the states it is handed over from as the robot saw them.
# Run from the repository root; each stage is skipped if its output exists (training resumes after a kill).
# About 35 + 35 min of data, 35 min of training, 10 min of evaluation on 2 cores.
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/context
bash $HERE/data_onpolicy.sh "$(bash models/pignav-sim-apt0/eval/version.sh 4)"   # expert folders + rollouts of version 4
RESUME=""
[ -f runs/ctx1/last/trainer_state.json ] && RESUME="--resume"
[ -f runs/ctx1/done ] || { pignav train --data data/ctx_neargoal_g --data data/ctx_neargoal_g --data data/ctx_neargoal_g \
  --data data/ctx_neargoal_g --data data/ctx_neargoal_d --data data/ctx_neargoal_d --data data/ctx_onpolicy \
  --data data/ctx_onpolicy --data data/ctx_onpolicy --data data/ctx_collide --data data/ctx_collide \
  --data data/ctx_collide --data data/turn_cl --data data/branch_cl --init "$(bash models/pignav-sim-apt0/eval/version.sh 4)" --context-frames 2 \
  --out runs/ctx1 --epochs 2 --steps-per-epoch 2250 --batch-size 64 --lr 2e-4 --warmup-steps 200 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 500 --seed 71 $RESUME && touch runs/ctx1/done; }
[ -f $HERE/eval_ctx1_s0.json ] || pignav-demo eval --model runs/ctx1/last --level all --episodes 50 \
  --json $HERE/eval_ctx1_s0.json
python -m pignav_demo.diagnose --frozen $HERE/eval_ctx1_s0.json --json $HERE/stuck_eval_ctx1_s0.json
python -m pignav_demo.diagnose --compare models/pignav-sim-apt0/eval/eval_apt0_s0.json $HERE/eval_ctx1_s0.json \
  --json $HERE/compare_v4_ctx1_s0.json
echo run.sh done
