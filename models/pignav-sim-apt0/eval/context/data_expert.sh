#!/usr/bin/env bash
# Session 12, part 1 of the data: the expert-only folders of version 4's recipe (clearance-keeping expert),
# as models/pignav-sim-apt0/eval/clearance/run.sh makes them. About 25 min on 2 cores. Run from the repo root.
set -euo pipefail
CL="--clearance-weight 3 --preferred-clearance 0.3"
[ -f data/turn_cl/dataset.json ] || pignav-demo datagen --scene 0 --trajectories 4000 --out data/turn_cl --workers 2 \
  --max-length 6 --max-frames 16 --recovery-prob 1.0 --seed 107 $CL
[ -f data/branch_cl/dataset.json ] || pignav-demo datagen --scene 0 --trajectories 400 --branches 4 --out data/branch_cl \
  --workers 2 --max-length 16 --seed 104 $CL
echo expert data done
