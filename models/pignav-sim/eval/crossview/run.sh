#!/usr/bin/env bash
# Ran on pignav-sim version 1: models/pignav-sim is version 2 since session 32 (restore version 1 with
# `git show 625ff5b^:models/pignav-sim/model.safetensors` and config.json, and point this script at it).
# Session 29: does cross-view pre-training of the encoder make the many-scene model steer? (pignav-sim, issue #4's
# zero-shot bar). Session 28 trained on goals in view across scenes 1-199 and the model still output the mean action:
# it never learned to compare the observation with the goal. Here the encoder is first pre-trained, without labels, to
# fill in a 90%-masked frame from a second frame of the same trajectory (at most 8 frames, 2 m, away) in one
# early-fusion pass (`pignav pretrain --pair-gap 8`), which it can only do by finding one view's content in the other.
# Then session 28's imitation recipe on the same data, 2 x 1000 steps from that encoder (session 28: 4 x 1000 from
# version 1), steering agreement in scenes 1000, 1001 and 5, and the benchmark in unseen scenes 1000-1002.
# Needs session 28's data (models/pignav-sim/eval/inview/run.sh makes it: about 30 min). Run from the repository root.
# About 25 min of pre-training, 35 min of training and 20 min of evaluation on the 2-core AMD.
# Each stage is skipped if its output exists (pre-training and training resume from their last checkpoint).
set -euo pipefail
HERE=models/pignav-sim/eval/crossview
PRE=runs/zs_xview_pre
RUN=runs/zs_xview
for d in data/zs_inview data/zs_expert; do
  [ -f $d/dataset.json ] || { echo "$d missing: run models/pignav-sim/eval/inview/run.sh's datagen first" >&2; exit 1; }
done
RESUME=""
[ -f $PRE/last/trainer_state.json ] && RESUME="--resume"
[ -f $PRE/done ] || { pignav pretrain --data data/zs_inview --data data/zs_expert --size tiny --image-size 64 \
  --patch-size 8 --depth 4 --pair-gap 8 --steps 600 --batch-size 128 --lr 1e-3 --warmup-steps 50 --val-every 200 \
  --save-every 100 --seed 291 --out $PRE $RESUME && touch $PRE/done; }
cp $PRE/log.jsonl $HERE/pretrain_log.jsonl
cp $PRE/reconstructions.png $HERE/reconstructions.png
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview --data data/zs_inview --data data/zs_expert \
  --init $PRE/last --out $RUN --epochs 2 --steps-per-epoch 1000 --batch-size 64 --lr 3e-4 --warmup-steps 200 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 281 $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log.jsonl
# open loop: steering agreement with the expert, 128 benchmark-posed pairs 1.5-4 m apart (as session 28)
for ck in epoch_001 epoch_002; do
  for s in 1000 1001 5; do
    [ -f $HERE/diagnose_${ck}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/$ck --scene $s --n 24 \
      --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_${ck}_s$s.json
  done
done
# closed loop: the three unseen layouts side by side, one thread each (the same thread count gives the same numbers)
for s in 1000 1001 1002; do
  [ -f $HERE/eval_xview_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model $RUN/last --scene $s --level all \
    --episodes 50 --json $HERE/eval_xview_s$s.json --quiet &
done
wait
