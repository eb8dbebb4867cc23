#!/bin/bash
# Lighter negatives (session 8): version 4's recipe with --negative-prob 0.1 and the default cap (16 spacings,
# 4 m) instead of 0.2 and 8 m; same data, steps and seed. Then the open-loop diagnostics and the two hard
# topomap evaluations whose JSONs sit next to this script (light_*.json). Run from the repository root; needs
# the datasets of version 4's record (MODEL_CARD.md) under data/ and version 3 (runs/dagger_r2/last).
# ~35 min training + ~12 min diagnostics + ~20 min evaluations on 2 cores.
set -euo pipefail
OUT=${OUT:-runs/ng_light}
pignav train --data data/neargoal_g --data data/neargoal_g --data data/neargoal_g --data data/neargoal_g \
  --data data/neargoal_d --data data/neargoal_d --data data/onpolicy_r2 --data data/onpolicy_r2 --data data/onpolicy_r1 \
  --data data/turn_apt0 --data data/branch_apt0 --data data/onpolicy_apt0 --init runs/dagger_r2/last \
  --out "$OUT" --epochs 2 --steps-per-epoch 3000 --batch-size 64 --lr 2e-4 --warmup-steps 200 --max-goal-frames 16 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.1 \
  --negative-min-distance 3 --save-every 500 --seed 51 ${RESUME:-}
D=models/pignav-sim-apt0/eval/ablation
M="$OUT/last"
python -m pignav_demo.diagnose --model "$M" --map-scores 50 --level hard --json $D/light_map_scores_hard_s0.json
python -m pignav_demo.diagnose --model "$M" --map-scores 50 --level hard --seed 1 --json $D/light_map_scores_hard_s1.json
python -m pignav_demo.diagnose --model "$M" --near-goal 50 --level hard --json $D/light_near_goal_hard_s0.json
pignav-demo eval --model "$M" --scene 0 --level hard --episodes 50 --mode topomap --json $D/light_topomap_hard_s0.json
pignav-demo eval --model "$M" --scene 0 --level hard --episodes 50 --mode topomap --seed 1 --json $D/light_topomap_hard_s1.json
