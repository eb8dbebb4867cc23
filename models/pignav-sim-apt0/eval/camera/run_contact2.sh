#!/usr/bin/env bash
# Session 19's next step (not run yet): a second round for runs/camct_rear (bundled as version 6 since session 22)
# (run_contact.sh rear: the rear-mounted 120 deg camera, fine-tuned with contact starts; 0.62 / 0.46 easy / medium).
# Its own on-policy round through its camera (hand-overs at its first 4 blocked moves, at random steps and near the
# goal, as run_onpolicy.sh; the clearance-keeping expert relabels), 5,000 more contact starts (a new seed), then 3000
# steps from it on all of the rear arm's data; then the policy alone on the first 50 episodes of each level, from
# contact starts, and at its own pins.
# Usage: bash models/pignav-sim-apt0/eval/camera/run_contact2.sh   (resumable; about 20 min of rollouts, 15 of
# contact data, 35 of training, 20 of evaluation on 2 cores)
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/camera
source $HERE/finetune.sh
IN=runs/camct_rear
[ -f $IN/done ] || bash $HERE/run_contact.sh rear
P=data/camct_rear
cam_onpolicy $IN/last ${P}_collide --rollouts 500 --handovers 4 --handover-at collision --resume-after 3 --seed 291
cam_onpolicy $IN/last ${P}_onpolicy --rollouts 300 --handovers 4 --min-steps 2 --max-steps 40 --seed 292
cam_onpolicy $IN/last ${P}_neargoal_d --rollouts 200 --handovers 6 --handover-at near-goal --min-length 2 \
  --max-length 6 --max-steps 60 --seed 294
C=data/contact_rear2
if [ ! -f $C/dataset.json ]; then
  rm -rf $C
  pignav-demo datagen --scene 0 --trajectories 5000 --out $C --workers 2 --seed 192 --quiet \
    --camera-hfov 120 --camera-forward -0.35 --clearance-weight 3 --contact-prob 1 --contact-gap 0.05 \
    --recovery-prob 0 --max-length 8 --max-frames 10
fi
python models/pignav-sim-apt0/eval/first_frames_view.py $C ${C}_first   # the contact states alone
OUT=runs/camct2_rear
D=(--data data/cam_rear --data data/contact_rear --data $C)
for f in collide collide onpolicy onpolicy neargoal_d; do D+=(--data data/camop_rear_$f --data ${P}_$f); done
for i in 1 2 3 4; do D+=(--data data/contact_rear_first --data ${C}_first); done
# session 22: with version 5's look-alike negatives for the distance head, which the camera fine-tunes left out
# (version 6 calls 14-16 % of far goals near: eval/v6/map_scores_hard_s0.json)
LOG=$HERE/ct2_rear_log.jsonl cam_finetune $OUT $IN/last 192 3000 "${D[@]}" --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8
for lv in easy medium hard; do
  [ -f $HERE/eval_ct2_rear_${lv}_s0.json ] || pignav-demo eval --model $OUT/last --level $lv --episodes 50 --quiet \
    --json $HERE/eval_ct2_rear_${lv}_s0.json
  [ -f $HERE/eval_ct_rear_${lv}_s0.json ] && python -m pignav_demo.diagnose --compare $HERE/eval_ct_rear_${lv}_s0.json \
    $HERE/eval_ct2_rear_${lv}_s0.json --json $HERE/compare_ct_ct2_rear_${lv}.json
done
[ -f $HERE/pinned_ct2_rear_s0.json ] || python -m pignav_demo.diagnose --model $OUT/last --pairs 0 --pinned 25 \
  --json $HERE/pinned_ct2_rear_s0.json
[ -f $HERE/escape_camct2_rear_easy.json ] || python models/pignav-sim-apt0/eval/contact/escape_probe.py \
  --model $OUT/last --json $HERE/escape_camct2_rear_easy.json
echo "camera contact round 2 done"
