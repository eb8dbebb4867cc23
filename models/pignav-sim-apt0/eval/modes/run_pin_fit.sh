#!/usr/bin/env bash
# Session 25: the capacity check of pin_fit.py. Expert drives from version 6's pins in 4 of its 8 failed easy
# episodes (2, 9, 11, 13; 60 drives each from the pin and poses within 10 cm / 10 degrees), then 500 steps from
# version 6 on them (their first frames x8) beside round 2's expert, contact and hand-over data (run_round2_v6.sh's
# folders), then the first waypoint at all 8 pins (shown and held out) and the policy alone on the first 25 easy
# episodes. A diagnostic trained on benchmark states: never bundled, never a benchmark result.
# Usage: bash models/pignav-sim-apt0/eval/modes/run_pin_fit.sh   (resumable; about 15 min on 2 cores)
set -euo pipefail
source models/pignav-sim-apt0/eval/camera/finetune.sh
P=models/pignav-sim-apt0/eval/modes
M=models/pignav-sim-apt0
need_v6 run_pin_fit.sh
python $P/pin_fit.py make $P/label_modes_v6_s0.json data/pinfit --show 2 9 11 13 --drives 60
python models/pignav-sim-apt0/eval/first_frames_view.py data/pinfit data/pinfit_first
D=(--data data/cam_rear --data data/contact_rear3_first --data data/r2v6_collide --data data/pinfit)
for i in 1 2 3 4 5 6 7 8; do D+=(--data data/pinfit_first); done
OUT=runs/pinfit
LOG=$P/pinfit_log.jsonl cam_finetune $OUT $M 252 500 "${D[@]}" --negative-prob 0.2 --negative-min-distance 3 \
  --negative-max-distance 8
python $P/pin_fit.py check $P/label_modes_v6_s0.json --model $OUT/last --show 2 9 11 13 --json $P/pin_fit_after.json
[ -f $P/eval_pinfit_easy25.json ] || pignav-demo eval --model $OUT/last --scene 0 --level easy --episodes 25 \
  --quiet --json $P/eval_pinfit_easy25.json
python -m pignav_demo.diagnose --compare $M/eval/v6/eval_apt0_s0.json $P/eval_pinfit_easy25.json \
  --json $P/compare_v6_pinfit_easy25.json
echo run_pin_fit.sh done
