#!/usr/bin/env bash
# Session 32: why navigation erases the matching, and a loss that keeps it. run_matching_kept.sh gave the far turn
# pairs about a fifth of every batch, and after 500 steps the yaw of unseen turns was gone all the same (35.0 deg
# against 35.0 for "no turn", prediction std 0.7 deg): D sums squared errors of x, y (in spacings: up to 16 for a
# goal 4 m away) and of cos, sin (at most 2), so a turn pair's whole loss is about 0.3 against a navigation sample's
# 10-40, and the yaw is under 1 % of the gradient. Across the in-view recoveries' targets the variances are about
# x 3.4, y 1.6, cos 0.05, sin 0.14 (waypoints; relative pose 6.7 / 3.6 / 0.08 / 0.16; target_variance.py, .json):
# --pose-weights 1,2,25,25 gives the four components about equal shares (cos and sin: the headings, which way the robot turns, as well as
# the turn pairs' yaw). The rest is run_matching_kept.sh: the same start (the pretext checkpoint), data, schedule,
# seed. Then, every 500 steps, the yaw of unseen turns (yaw_error.py) and steering agreement (diagnose) in unseen
# scenes 1000 and 1001 and training scene 5. Needs run_matching_kept.sh's pretext checkpoint and far view (it makes
# them if missing). Run from the repository root; about 20 + 8 min on session 32's 2-core AMD (AVX-512).
set -euo pipefail
HERE=models/pignav-sim/eval/pair
PRE=runs/pair_pretext
RUN=${RUN:-runs/zs_pair_pw}
TAG=${TAG:-pw}
BF16=${BF16:-off}  # float32, as the bundled run (--bf16 auto was AMX-only then); BF16=auto RUN=... TAG=pwbf16: bf16
[ -f $PRE/model.safetensors ] || python models/pignav-sim/eval/matching/stem_probe.py stack 600 \
  $HERE/pretext_stack_far_s32.json far $PRE
[ -f $HERE/yaw_pretext_s32.json ] || python models/pignav-sim/eval/matching/yaw_error.py $PRE data/rot_unseen \
  $HERE/yaw_pretext_s32.json > /dev/null
python models/pignav-sim-apt0/eval/first_frames_view.py data/rot20 data/rot20_far --sample-frames 3 --goal-end
FAR=$(printf -- '--data data/rot20_far %.0s' 1 2 3 4 5 6 7 8)
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview --data data/zs_inview --data data/zs_expert --data data/rot20 \
  $FAR --init $PRE --out $RUN --epochs 3 --steps-per-epoch 500 --batch-size 64 --lr 3e-4 --warmup-steps 100 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --pose-weights 1,2,25,25 \
  --save-every 250 --seed 312 --bf16 $BF16 $RESUME && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log_pose_weights$([ $TAG = pw ] || echo _$TAG).jsonl
for k in 1 2 3; do
  ck=$(printf epoch_%03d $k)
  [ -f $HERE/yaw_${TAG}_$ck.json ] || python models/pignav-sim/eval/matching/yaw_error.py $RUN/$ck data/rot_unseen \
    $HERE/yaw_${TAG}_$ck.json > /dev/null
  for s in 1000 1001 5; do
    [ -f $HERE/diagnose_${TAG}_${ck}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/$ck --scene $s --n 24 \
      --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_${TAG}_${ck}_s$s.json > /dev/null
  done
done
