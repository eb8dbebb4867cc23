#!/usr/bin/env bash
# Session 20: is the on-policy round needed before the contact starts? (issue #4; docs/training.md, "Session 20")
# run_contact.sh rear reached 0.62 / 0.46 (easy / medium, policy alone) in three fine-tunes of version 5 through the
# rear camera: expert drives (run.sh rear), an on-policy round (run_onpolicy.sh rear), then contact starts. Here the
# middle one is left out: session 16's expert-only checkpoint (runs/cam_rear) is fine-tuned 1500 steps on its
# expert data plus the same contact starts (same command and seed as run_contact.sh, so the same data/contact_rear;
# the contact states x5), then the policy alone on the first 50 easy and 50 medium episodes, episode by episode
# against the expert-only start and against run_contact.sh's model.
# Usage: bash models/pignav-sim-apt0/eval/camera/run_contact_direct.sh   (resumable; on a 2-core CPU without AMX
# about 20 min of contact data, 40 of training, 15 of evaluation)
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/camera
source $HERE/finetune.sh
CAM="--camera-hfov 120 --camera-forward -0.35"
IN=runs/cam_rear
[ -f $IN/done ] || bash $HERE/run.sh rear
C=data/contact_rear  # run_contact.sh rear's command
if [ ! -f $C/dataset.json ]; then
  rm -rf $C
  pignav-demo datagen --scene 0 --trajectories 5000 --out $C --workers 2 --seed 191 --quiet $CAM \
    --clearance-weight 3 --contact-prob 1 --contact-gap 0.05 --recovery-prob 0 --max-length 8 --max-frames 10
fi
python models/pignav-sim-apt0/eval/first_frames_view.py $C ${C}_first
OUT=runs/camcd_rear
D=(--data data/cam_rear --data $C)
for i in 1 2 3 4; do D+=(--data ${C}_first); done
LOG=$HERE/cd_rear_log.jsonl cam_finetune $OUT $IN/last 191 1500 "${D[@]}"
for lv in easy medium; do
  [ -f $HERE/eval_cd_rear_${lv}_s0.json ] || pignav-demo eval --model $OUT/last --level $lv --episodes 50 --quiet \
    --json $HERE/eval_cd_rear_${lv}_s0.json
  for base in rear ct_rear; do  # against the expert-only start and against the model with the on-policy round
    python -m pignav_demo.diagnose --compare $HERE/eval_${base}_${lv}_s0.json $HERE/eval_cd_rear_${lv}_s0.json \
      --json $HERE/compare_${base}_cd_rear_${lv}.json
  done
done
echo "camera contact direct done"
