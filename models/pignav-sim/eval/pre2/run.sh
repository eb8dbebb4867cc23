#!/usr/bin/env bash
# Ran on pignav-sim version 1: models/pignav-sim is version 2 since session 32 (restore version 1 with
# `git show 625ff5b^:models/pignav-sim/model.safetensors` and config.json, and point this script at it).
# A candidate pignav-sim version 2 (session 11; not bundled: no gain over version 1, docs/training.md "Session 11"):
# version 1 was plain imitation on 40 scenes and never steered (0-10 % of easy goals in unseen layouts). This
# applies what made pignav-sim-apt0 steer and leave walls (docs/training.md, sessions 2, 3 and 10) to the
# many-scene pretraining, on scene seeds 1-199 (never 0, never >= 1000):
# short recoveries from rotated starts, branched routes, long expert drives, one on-policy round of version 1
# relabelled by the expert, all labelled by the clearance-keeping expert; goals up to 4 m (16 frames) ahead,
# look-alike negatives for the distance head; 6000 steps from version 1.
# Run from the repository root. About 65 min of data generation, 45 min of training and 13 min of evaluation
# on 2 cores. Each stage is skipped if its output exists, so the script can be rerun after a kill (training
# resumes from its last checkpoint).
set -euo pipefail
HERE=models/pignav-sim/eval/pre2
CL="--clearance-weight 3 --preferred-clearance 0.3"
SCENES=$(for s in $(seq 1 199); do printf -- "--scene %d " "$s"; done)
[ -f data/pre_turn/dataset.json ] || pignav-demo datagen $SCENES --trajectories 20 --out data/pre_turn --workers 2 \
  --max-length 6 --max-frames 16 --recovery-prob 1.0 --seed 201 $CL
[ -f data/pre_branch/dataset.json ] || pignav-demo datagen $SCENES --trajectories 2 --branches 4 --out data/pre_branch \
  --workers 2 --max-length 16 --seed 202 $CL
[ -f data/pre_expert/dataset.json ] || pignav-demo datagen $SCENES --trajectories 5 --out data/pre_expert --workers 2 \
  --max-length 16 --seed 203 $CL
[ -f data/pre_onpolicy/dataset.json ] || pignav-demo onpolicy --model models/pignav-sim $SCENES --rollouts 3 \
  --handovers 4 --min-steps 2 --max-steps 40 --max-frames 16 --out data/pre_onpolicy --workers 2 --seed 204 $CL
RESUME=""
[ -f runs/pre2/last/trainer_state.json ] && RESUME="--resume"
[ -f runs/pre2/done ] || { pignav train --data data/pre_turn --data data/pre_branch --data data/pre_expert \
  --data data/pre_onpolicy --data data/pre_onpolicy --init models/pignav-sim --out runs/pre2 \
  --epochs 2 --steps-per-epoch 3000 --batch-size 64 --lr 3e-4 --warmup-steps 200 --max-goal-frames 16 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 500 --seed 71 $RESUME && touch runs/pre2/done; }
# the three unseen layouts side by side, one thread each (2 cores; the same thread count gives the same numbers)
for s in 1000 1001 1002; do
  [ -f $HERE/eval_pre2_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model runs/pre2/last --scene $s --level all \
    --episodes 50 --json $HERE/eval_pre2_s$s.json --quiet &
done
wait
