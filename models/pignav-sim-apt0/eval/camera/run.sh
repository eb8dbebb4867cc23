#!/usr/bin/env bash
# Session 16: does a wider, centre-mounted camera help the policy alone? (issue #4; docs/training.md, "Session 16")
# The standard camera sits 0.2 m ahead of the robot's centre with a 90 deg view: only contacts within 22 deg of the
# heading are visible (round2/blind_zone.py). Here the same expert drives are rendered twice, through the standard
# camera and through a 120 deg camera at the centre (--camera-hfov 120 --camera-forward 0), and version 5 is
# fine-tuned on each for the same 1500 steps; the policy alone is then evaluated through the camera it was
# fine-tuned on (the checkpoint records it; `pignav-demo eval` renders it).
# Usage: bash models/pignav-sim-apt0/eval/camera/run.sh std|wide|rear   (resumable; about 5 min of data, 12 of training,
# 7 of evaluation each on 2 cores). Bias: version 5 learned on the standard camera, so 1500 steps favour "std".
set -euo pipefail
source models/pignav-sim-apt0/eval/camera/finetune.sh
TAG=${1:?usage: run.sh std|wide|rear}
HERE=models/pignav-sim-apt0/eval/camera
CAM=""
[ "$TAG" = wide ] && CAM="--camera-hfov 120 --camera-forward 0"
# session 17: 120 deg at the robot's back edge (0.35 m behind the centre; the render hides the robot): it sees
# contacts up to 115 deg off the heading, the whole side (round2/blind_zone.py), where the centre one sees 60
[ "$TAG" = rear ] && CAM="--camera-hfov 120 --camera-forward -0.35"
DATA=data/cam_$TAG
OUT=runs/cam_$TAG
[ -f $DATA/dataset.json ] || { rm -rf $DATA; pignav-demo datagen --scene 0 --trajectories 400 --seed 171 \
  --clearance-weight 3 --recovery-prob 0.5 --max-length 8 --max-frames 40 --workers 2 --quiet $CAM --out $DATA; }
LOG=$HERE/${TAG}_log.jsonl cam_finetune $OUT "$(bash models/pignav-sim-apt0/eval/version.sh 5)" 161 1500 --data $DATA
[ -f $HERE/eval_${TAG}_easy_s0.json ] || pignav-demo eval --model $OUT/last --level easy --episodes 50 --quiet \
  --json $HERE/eval_${TAG}_easy_s0.json
[ -f $HERE/eval_${TAG}_medium_s0.json ] || pignav-demo eval --model $OUT/last --level medium --episodes 50 --quiet \
  --json $HERE/eval_${TAG}_medium_s0.json
# episode by episode, std against each other arm that is done (gained / lost / sign test)
for other in wide rear; do
  if [ -f $HERE/eval_std_medium_s0.json ] && [ -f $HERE/eval_${other}_medium_s0.json ]; then
    for lv in easy medium; do
      python -m pignav_demo.diagnose --compare $HERE/eval_std_${lv}_s0.json $HERE/eval_${other}_${lv}_s0.json \
        --json $HERE/compare_std_${other}_${lv}.json
    done
  fi
done
