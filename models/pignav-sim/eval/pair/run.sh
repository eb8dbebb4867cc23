#!/usr/bin/env bash
# Session 31: the zero-shot model with the pair goal embedding (PigNavConfig.goal_embed="pair": the goal's tokens from
# a convolutional stem over goal and observation stacked). The turn-in-place pretext (models/pignav-sim/eval/matching/
# stem_probe.py) showed it learning to tell two views apart from scratch within 300 steps where every model with the
# paper's goal embedding stayed constant. Here: the tiny ViT (64 px, patch 8, depth 4) with it, from random weights, on
# session 28's many-scene navigation data (in-view recoveries and expert drives of scene seeds 1-199, version 6's
# rear 120 deg camera) plus session 30's turns in place (scenes 1-20), 3 x 1000 steps, version 6's loss and per-waypoint
# weights. Then steering agreement (diagnose) per epoch in unseen scenes 1000 and 1001 and training scene 5, the
# yaw between two views of unseen spots (yaw_error.py), and the benchmark in scenes 1000-1002.
# Needs models/pignav-sim/eval/inview/run.sh's data and models/pignav-sim/eval/matching/run.sh's turns.
# Run from the repository root. About 65 min of training and 25 min of evaluation on the 2-core AMD; stages are skipped
# when their output exists (training resumes from its last checkpoint).
set -euo pipefail
HERE=models/pignav-sim/eval/pair
RUN=runs/zs_pair
EPOCHS=${EPOCHS:-3}
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview --data data/zs_inview --data data/zs_expert --data data/rot20 \
  --size tiny --image-size 64 --patch-size 8 --depth 4 --goal-embed pair --out $RUN --epochs $EPOCHS \
  --steps-per-epoch 1000 --batch-size 64 --lr 3e-4 --warmup-steps 200 --max-goal-frames 16 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 311 --bf16 off $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log.jsonl
for k in $(seq 1 $EPOCHS); do
  ck=$(printf epoch_%03d $k)
  [ -f $HERE/yaw_$ck.json ] || python models/pignav-sim/eval/matching/yaw_error.py $RUN/$ck data/rot_unseen \
    $HERE/yaw_$ck.json > /dev/null
  for s in 1000 1001 5; do
    [ -f $HERE/diagnose_${ck}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/$ck --scene $s --n 24 \
      --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_${ck}_s$s.json > /dev/null
  done
done
# closed loop: the three unseen layouts side by side, one thread each (the same thread count gives the same numbers)
for s in 1000 1001 1002; do
  [ -f $HERE/eval_pair_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model $RUN/last --scene $s --level all \
    --episodes 50 --json $HERE/eval_pair_s$s.json --quiet &
done
wait
