#!/usr/bin/env bash
# Session 19: contact states at scale through a camera that sees the contact (issue #4; docs/training.md, "Session
# 19"). ../contact/run.sh gave version 5 (standard camera) 4,454 contact starts (`datagen --contact-prob 1`) and it
# still drove straight on at its own pins, where the contact is in its view at 10 % of the steps. The rear camera
# (120 deg at the robot's back edge) sees it at every pinned step, and session 17's rear model still drove straight
# on, with only a few thousand hand-over states to learn from. Here: the same contact starts (same seed, so the same
# poses and labels; only the frames differ) rendered through the arm's camera, and its session-17 checkpoint
# (runs/camop_TAG, after run_onpolicy.sh TAG) fine-tuned 1500 more steps on its own data plus those (the contact
# states x5); then the policy alone on the first 50 easy and 50 medium episodes (rear: and hard), at its own pinned
# steps, and from contact starts on the benchmark's easy routes (../contact/escape_probe.py).
# Usage: bash models/pignav-sim-apt0/eval/camera/run_contact.sh rear|std   (resumable; about 15 min of data, 17 of
# training, 12 of evaluation on 2 cores)
set -euo pipefail
source models/pignav-sim-apt0/eval/camera/finetune.sh
TAG=${1:?usage: run_contact.sh rear|std}
HERE=models/pignav-sim-apt0/eval/camera
case $TAG in rear) CAM="--camera-hfov 120 --camera-forward -0.35" ;; std) CAM="" ;;
  *) echo "usage: run_contact.sh rear|std" >&2; exit 2 ;; esac
IN=runs/camop_$TAG
[ -f $IN/done ] || bash $HERE/run_onpolicy.sh "$TAG"
C=data/contact_$TAG
# the standard camera's contact data is ../contact/run.sh's data/contact_cl (the same command): reuse it
[ "$TAG" = std ] && [ -f data/contact_cl/dataset.json ] && C=data/contact_cl
if [ ! -f $C/dataset.json ]; then
  rm -rf $C
  pignav-demo datagen --scene 0 --trajectories 5000 --out $C --workers 2 --seed 191 --quiet $CAM \
    --clearance-weight 3 --contact-prob 1 --contact-gap 0.05 --recovery-prob 0 --max-length 8 --max-frames 10
fi
python models/pignav-sim-apt0/eval/first_frames_view.py $C ${C}_first   # the contact states alone
P=data/camop_$TAG
OUT=runs/camct_$TAG
D=(--data data/cam_$TAG --data $C)
for f in collide collide collide onpolicy onpolicy onpolicy neargoal_d neargoal_d; do D+=(--data ${P}_$f); done
for i in 1 2 3 4; do D+=(--data ${C}_first); done
LOG=$HERE/ct_${TAG}_log.jsonl cam_finetune $OUT $IN/last 191 1500 "${D[@]}"
for lv in easy medium; do
  [ -f $HERE/eval_ct_${TAG}_${lv}_s0.json ] || pignav-demo eval --model $OUT/last --level $lv --episodes 50 --quiet \
    --json $HERE/eval_ct_${TAG}_${lv}_s0.json
  python -m pignav_demo.diagnose --compare $HERE/eval_op_${TAG}_${lv}_s0.json $HERE/eval_ct_${TAG}_${lv}_s0.json \
    --json $HERE/compare_op_ct_${TAG}_${lv}.json
done
[ -f $HERE/pinned_ct_${TAG}_s0.json ] || python -m pignav_demo.diagnose --model $OUT/last --pairs 0 --pinned 25 \
  --json $HERE/pinned_ct_${TAG}_s0.json
for M in $IN $OUT; do  # from contact starts along the benchmark's first 50 easy routes, through the arm's camera
  J=$HERE/escape_$(basename $M)_easy.json
  [ -f $J ] || python models/pignav-sim-apt0/eval/contact/escape_probe.py --model $M/last --json $J
done
if [ -f $HERE/eval_ct_std_medium_s0.json ] && [ -f $HERE/eval_ct_rear_medium_s0.json ]; then  # both arms done
  for lv in easy medium; do
    python -m pignav_demo.diagnose --compare $HERE/eval_ct_std_${lv}_s0.json $HERE/eval_ct_rear_${lv}_s0.json \
      --json $HERE/compare_ct_std_rear_${lv}.json
  done
fi
[ "$TAG" = std ] || [ -f $HERE/eval_ct_rear_hard_s0.json ] || pignav-demo eval --model $OUT/last --level hard \
  --episodes 50 --quiet --json $HERE/eval_ct_rear_hard_s0.json
echo "camera contact $TAG done"
