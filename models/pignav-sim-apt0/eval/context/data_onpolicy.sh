#!/usr/bin/env bash
# Session 12's on-policy scene-0 data (docs/training.md, "Session 12"): rollouts of MODEL (version 4 in sessions
# 12-14), every label from the clearance-keeping expert, each drive carrying the two frames the robot saw before
# its hand-over (--context-prefix 2; never samples themselves). Also makes the expert folders (data_expert.sh).
# Usage: bash models/pignav-sim-apt0/eval/context/data_onpolicy.sh [MODEL [PREFIX [SEED]]]
#   MODEL default models/pignav-sim-apt0; folders data/PREFIX_* (default ctx); seeds SEED+1..SEED+4 (default 130).
# Each folder is skipped if it exists. About 35 + 35 min on 2 cores.
set -euo pipefail
MODEL=${1:-models/pignav-sim-apt0}
P=data/${2:-ctx}
S=${3:-130}
bash models/pignav-sim-apt0/eval/context/data_expert.sh   # data/turn_cl, data/branch_cl
CL="--clearance-weight 3 --preferred-clearance 0.3"
ON="pignav-demo onpolicy --model $MODEL --scene 0 --max-frames 16 --context-prefix 2 --workers 2 $CL"
[ -f ${P}_collide/dataset.json ] || $ON --rollouts 800 --handovers 4 --handover-at collision --resume-after 3 \
  --out ${P}_collide --seed $((S + 1))
[ -f ${P}_onpolicy/dataset.json ] || $ON --rollouts 500 --handovers 4 --min-steps 2 --max-steps 40 \
  --out ${P}_onpolicy --seed $((S + 2))
[ -f ${P}_neargoal_g/dataset.json ] || $ON --rollouts 500 --handovers 6 --handover-at near-goal --guard \
  --min-length 2 --max-length 8 --max-steps 60 --out ${P}_neargoal_g --seed $((S + 3))
[ -f ${P}_neargoal_d/dataset.json ] || $ON --rollouts 300 --handovers 6 --handover-at near-goal \
  --min-length 2 --max-length 6 --max-steps 60 --out ${P}_neargoal_d --seed $((S + 4))
