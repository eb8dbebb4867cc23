#!/usr/bin/env bash
# Ran on pignav-sim version 1: models/pignav-sim is version 2 since session 32 (restore version 1 with
# `git show 625ff5b^:models/pignav-sim/model.safetensors` and config.json, and point this script at it).
# Session 28: can the many-scene model learn to steer toward a goal it can see? (pignav-sim, issue #4's zero-shot bar)
# Sessions 11 and 15 trained on scene seeds 1-199 and the model never steered, not even in its training scenes
# (open-loop steering error = "straight ahead"). Their turn-around data rotated the start 34-92 deg away from the
# route, through the 90 deg camera: the way ahead was mostly out of view, so across apartments the right turn could not
# be read from the images, only memorised (which scene 0's model did). Here every short recovery starts rotated
# 5-55 deg (datagen --recovery-angle), inside the half field of view of version 6's rear-mounted 120 deg camera, so the
# expert's first moves turn toward what the robot sees; plus longer expert drives. 4 x 1000 steps from version 1,
# version 6's loss and per-waypoint weights. Then steering agreement (diagnose) at each epoch in unseen scenes 1000 and
# 1001 and training scene 5, and the benchmark in scenes 1000-1002.
# Run from the repository root. About 30 min of data, 70 min of training and 20 min of evaluation on the 2-core AMD.
# Each stage is skipped if its output exists (training resumes from its last checkpoint).
set -euo pipefail
HERE=models/pignav-sim/eval/inview
RUN=runs/zs_inview
CAM="--camera-hfov 120 --camera-forward -0.35"
CL="--clearance-weight 3 --preferred-clearance 0.3"
SCENES=$(for s in $(seq 1 199); do printf -- "--scene %d " "$s"; done)
made() { [ -f "$1/dataset.json" ] || { rm -rf "$1"; false; }; }  # a killed run's partial folder is redone
made data/zs_inview || pignav-demo datagen $SCENES --trajectories 25 --out data/zs_inview --workers 2 --quiet \
  --max-length 4 --max-frames 16 --recovery-prob 1.0 --recovery-angle 5 55 --seed 401 $CAM $CL
made data/zs_expert || pignav-demo datagen $SCENES --trajectories 4 --out data/zs_expert --workers 2 --quiet \
  --max-length 12 --max-frames 48 --seed 402 $CAM $CL
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview --data data/zs_inview --data data/zs_expert \
  --init models/pignav-sim --out $RUN --epochs 4 --steps-per-epoch 1000 --batch-size 64 --lr 3e-4 --warmup-steps 200 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 281 $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log.jsonl
# open loop: steering agreement with the expert, 128 benchmark-posed pairs 1.5-4 m apart (sessions 11 and 15 used 64)
for ck in epoch_001 epoch_002 epoch_003 epoch_004; do
  for s in 1000 1001 5; do
    [ -f $HERE/diagnose_${ck}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/$ck --scene $s --n 24 \
      --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_${ck}_s$s.json
  done
done
# closed loop: the three unseen layouts side by side, one thread each (the same thread count gives the same numbers)
for s in 1000 1001 1002; do
  [ -f $HERE/eval_inview_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model $RUN/last --scene $s --level all \
    --episodes 50 --json $HERE/eval_inview_s$s.json --quiet &
done
wait
