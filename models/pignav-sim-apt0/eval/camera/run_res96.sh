#!/usr/bin/env bash
# Session 25: does input resolution limit the policy at its pins? Version 6 and round 2 see the world at 64 px
# (8 x 8 patches of 8 px, 15 degrees of the rear camera's 120 each), and their failed episodes end pressed against a
# door jamb or a bed corner they drive into a few centimetres deep. The data is rendered at 96 px and resized at
# training time, so the same data trains a 96 px model with no new rendering. This is run_round2_v6.sh's training
# step (the same data, seed, steps, loss and negatives, from version 6) at --image-size 96: 12 x 12 patches,
# version 6's position embeddings interpolated. The control is round 2 itself (eval/r2v6/, 64 px), so the two differ
# only in the input resolution. Then the policy alone on the benchmark's first 50 episodes of each level, compared
# episode by episode with round 2 and with version 6.
# Makes run_round2_v6.sh's data folders (data/cam_rear, data/contact_rear3{,_first}, data/r2v6_*) when missing.
# Usage: bash models/pignav-sim-apt0/eval/camera/run_res96.sh   (resumable)
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/camera
source $HERE/finetune.sh
M=models/pignav-sim-apt0
need_v6 run_res96.sh
r2v6_data
OUT=runs/r2v6_96
r2v6_mix
LOG=$HERE/r2v6_96_log.jsonl cam_finetune $OUT $M 193 ${STEPS:-1500} "${R2V6_DATA[@]}" --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --image-size 96
J=$M/eval/res96
alone_vs_v6 $OUT/last $J
python -m pignav_demo.diagnose --compare $M/eval/r2v6/eval_apt0_s0.json $J/eval_apt0_s0.json \
  --json $J/compare_r2v6_eval_apt0_s0.json
echo "run_res96.sh done"
