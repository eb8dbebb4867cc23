#!/usr/bin/env bash
# Session 17: the camera test with an on-policy round (issue #4; docs/training.md, "Session 17"). Session 16's
# expert-only fine-tunes (run.sh std|wide|rear) lack the labels DAgger gives: rollouts of the policy itself, the expert
# taking over where it is blocked or wanders. If the standard camera cannot see the wall that blocks the robot,
# those labels are ambiguous for it and learnable through a wider one. Here each arm's session-16 checkpoint
# (runs/cam_TAG) drives through its own camera (the checkpoint records it; onpolicy renders it), the
# clearance-keeping expert relabels (same seeds for both arms), and it is fine-tuned 1500 more steps on its
# expert data plus the new rollouts; then the policy alone on the benchmark's first 50 easy and 50 medium episodes.
# Usage: bash models/pignav-sim-apt0/eval/camera/run_onpolicy.sh std|wide|rear   (after run.sh TAG; resumable)
# About 20 min of rollouts, 16 of training, 8 of evaluation per arm on 2 cores.
set -euo pipefail
source models/pignav-sim-apt0/eval/camera/finetune.sh
TAG=${1:?usage: run_onpolicy.sh std|wide|rear}
HERE=models/pignav-sim-apt0/eval/camera
IN=runs/cam_$TAG
[ -f $IN/done ] || bash $HERE/run.sh "$TAG"
P=data/camop_$TAG
cam_onpolicy $IN/last ${P}_collide --rollouts 500 --handovers 4 --handover-at collision --resume-after 3 --seed 271
cam_onpolicy $IN/last ${P}_onpolicy --rollouts 300 --handovers 4 --min-steps 2 --max-steps 40 --seed 272
cam_onpolicy $IN/last ${P}_neargoal_d --rollouts 200 --handovers 6 --handover-at near-goal --min-length 2 \
  --max-length 6 --max-steps 60 --seed 274
OUT=runs/camop_$TAG
D=(--data data/cam_$TAG)
for f in collide collide collide onpolicy onpolicy onpolicy neargoal_d neargoal_d; do D+=(--data ${P}_$f); done
LOG=$HERE/op_${TAG}_log.jsonl cam_finetune $OUT $IN/last 162 1500 "${D[@]}"
for lv in easy medium; do
  [ -f $HERE/eval_op_${TAG}_${lv}_s0.json ] || pignav-demo eval --model $OUT/last --level $lv --episodes 50 --quiet \
    --json $HERE/eval_op_${TAG}_${lv}_s0.json
done
for other in wide rear; do  # each arm that is done, episode by episode against the standard camera's
  if [ -f $HERE/eval_op_std_medium_s0.json ] && [ -f $HERE/eval_op_${other}_medium_s0.json ]; then
    for lv in easy medium; do
      python -m pignav_demo.diagnose --compare $HERE/eval_op_std_${lv}_s0.json $HERE/eval_op_${other}_${lv}_s0.json \
        --json $HERE/compare_op_std_${other}_${lv}.json
    done
  fi
done
echo "camera on-policy $TAG done"
