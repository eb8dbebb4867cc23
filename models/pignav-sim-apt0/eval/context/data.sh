#!/usr/bin/env bash
# Session 12: data for a policy that sees frames of context (its own last frames), scene 0, all labels by the
# clearance-keeping expert. Hand-overs at the blocked moves of version 4 come first: they are the states a
# context frame can tell apart (the robot has not moved). Then version 4's recipe with fresh rollouts of
# version 4 (the final approach too). Each stage is skipped if its output exists. Run from the repo root.
set -euo pipefail
CL="--clearance-weight 3 --preferred-clearance 0.3"
[ -f data/ctx_collide/dataset.json ] || pignav-demo onpolicy --model models/pignav-sim-apt0 --scene 0 --rollouts 1000 \
  --handovers 4 --handover-at collision --resume-after 3 --max-frames 16 --out data/ctx_collide --workers 2 --seed 131 $CL
[ -f data/onpolicy_cl/dataset.json ] || pignav-demo onpolicy --model models/pignav-sim-apt0 --scene 0 --rollouts 700 \
  --handovers 4 --min-steps 2 --max-steps 40 --max-frames 16 --out data/onpolicy_cl --workers 2 --seed 111 $CL
[ -f data/turn_cl/dataset.json ] || pignav-demo datagen --scene 0 --trajectories 4000 --out data/turn_cl --workers 2 \
  --max-length 6 --max-frames 16 --recovery-prob 1.0 --seed 107 $CL
[ -f data/neargoal_g5/dataset.json ] || pignav-demo onpolicy --model models/pignav-sim-apt0 --scene 0 --rollouts 600 \
  --handovers 6 --handover-at near-goal --guard --min-length 2 --max-length 8 --max-steps 60 --max-frames 16 \
  --out data/neargoal_g5 --workers 2 --seed 141 $CL
[ -f data/neargoal_d5/dataset.json ] || pignav-demo onpolicy --model models/pignav-sim-apt0 --scene 0 --rollouts 500 \
  --handovers 6 --handover-at near-goal --min-length 2 --max-length 6 --max-steps 60 --max-frames 16 \
  --out data/neargoal_d5 --workers 2 --seed 142 $CL
[ -f data/branch_cl/dataset.json ] || pignav-demo datagen --scene 0 --trajectories 400 --branches 4 --out data/branch_cl \
  --workers 2 --max-length 16 --seed 104 $CL
echo data done
