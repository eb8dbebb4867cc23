#!/bin/bash
# Ablation (session 7): version 4's recipe without look-alike negatives (same data, steps, seed), then the
# two open-loop diagnostics whose JSONs sit next to this script. Run from the repository root; needs the
# datasets of version 4's record (MODEL_CARD.md) under data/ and version 3 (runs/dagger_r2/last) to start from.
# ~34 min training + ~8 min diagnostics on 2 cores. val_log.jsonl = the run's validation lines of log.jsonl.
set -euo pipefail
OUT=${OUT:-runs/ng_noneg}
pignav train --data data/neargoal_g --data data/neargoal_g --data data/neargoal_g --data data/neargoal_g \
  --data data/neargoal_d --data data/neargoal_d --data data/onpolicy_r2 --data data/onpolicy_r2 --data data/onpolicy_r1 \
  --data data/turn_apt0 --data data/branch_apt0 --data data/onpolicy_apt0 --init runs/dagger_r2/last \
  --out "$OUT" --epochs 2 --steps-per-epoch 3000 --batch-size 64 --lr 2e-4 --warmup-steps 200 --max-goal-frames 16 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --save-every 500 --seed 51 ${RESUME:-}
D=models/pignav-sim-apt0/eval/ablation
python -m pignav_demo.diagnose --model "$OUT/last" --map-scores 50 --level hard --json $D/map_scores_noneg.json
python -m pignav_demo.diagnose --model "$OUT/last" --near-goal 50 --level hard --json $D/near_goal_noneg.json
