#!/bin/bash
# Is version 4 under-trained? (session 8) Version 4 (= runs/ng1/last) trained 6000 more steps on its own recipe
# (same data and negatives, seed 52), then the policy alone on all three levels and the map stack on the hard
# level; JSONs next to this script (more_*.json). Run from the repository root; needs version 4's datasets
# (MODEL_CARD.md) under data/. ~33 min training + ~7 + ~10 min evaluations on 2 cores.
set -euo pipefail
OUT=${OUT:-runs/ng_more}
pignav train --data data/neargoal_g --data data/neargoal_g --data data/neargoal_g --data data/neargoal_g \
  --data data/neargoal_d --data data/neargoal_d --data data/onpolicy_r2 --data data/onpolicy_r2 --data data/onpolicy_r1 \
  --data data/turn_apt0 --data data/branch_apt0 --data data/onpolicy_apt0 --init "$(bash models/pignav-sim-apt0/eval/version.sh 4)" \
  --out "$OUT" --epochs 2 --steps-per-epoch 3000 --batch-size 64 --lr 2e-4 --warmup-steps 200 --max-goal-frames 16 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 500 --seed 52 ${RESUME:-}
D=models/pignav-sim-apt0/eval/ablation
pignav-demo eval --model "$OUT/last" --scene 0 --level all --episodes 50 --json $D/more_eval_s0.json
pignav-demo eval --model "$OUT/last" --scene 0 --level hard --episodes 50 --mode topomap --json $D/more_topomap_hard_s0.json
