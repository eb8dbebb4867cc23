#!/usr/bin/env bash
# Session 34: does a checkpoint back off a wall it touches? (1) closed loop, scene 1000's first 25 easy episodes:
# at every pinned step (a move blocked within its first centimetre) where the wall is, the angle of the policy's
# first waypoint from straight ahead and from the expert's move (`pignav_demo.diagnose --pinned`); (2) open loop,
# the contact starts of data/zs_contact that `pignav train` holds out (5 % by name): the median angle between the
# 2nd waypoint and the expert's at the start frame, against later frames (handover_fit.py). Writes
# pinned_TAG_s1000.json and contact_fit_TAG_val.json here (kept if there).
#   bash models/pignav-sim/eval/contact/checks.sh MODEL TAG
set -euo pipefail
HERE=models/pignav-sim/eval/contact
MODEL=$1 TAG=$2
[ -f $HERE/pinned_${TAG}_s1000.json ] || OMP_NUM_THREADS=1 python -m pignav_demo.diagnose --model $MODEL --scene 1000 \
  --n 24 --pairs 0 --pinned 25 --level easy --json $HERE/pinned_${TAG}_s1000.json > /dev/null
[ -f $HERE/contact_fit_${TAG}_val.json ] || OMP_NUM_THREADS=1 python models/pignav-sim-apt0/eval/context/handover_fit.py \
  $MODEL --data data/zs_contact --split val --json $HERE/contact_fit_${TAG}_val.json > /dev/null
python - "$HERE" "$TAG" <<'PY'
import json, sys
here, tag = sys.argv[1:]
p = json.load(open(f"{here}/pinned_{tag}_s1000.json"))["pinned"]
f = next(iter(json.load(open(f"{here}/contact_fit_{tag}_val.json")).values()))
print(f"{tag}: pinned steps {p['pinned_steps']} in {p['episodes_with_pinned_steps']} of {p['episodes']} easy episodes; "
      f"policy's move {p['policy_move_deg_median_abs']:.1f} deg off ahead, {p['angle_policy_to_expert_deg_median']:.1f} "
      f"off the expert's; held-out contact starts: 2nd waypoint {f['hand-over frames']['heading_err_deg_median']} deg "
      f"off the expert's (frames 3+: {f['frames 3+ of the drives']['heading_err_deg_median']})")
PY
