#!/usr/bin/env bash
# Session 18: do augmentation crops cost the policy its precision at door frames? Every failed easy episode of
# version 5 pins itself once, at a door jamb or a furniture corner at the edge of its view, and stays there
# (`python models/pignav-sim-apt0/eval/crop/pinned_views.py`). A random crop keeps 90-100 % of the image side at a
# random place: it moves (or cuts off) that edge by up to 6 px of 64, while the labels stay, so the
# model is taught that a few pixels of lateral position do not matter, which is the margin of a doorway.
# Usage: bash run.sh nocrop   (version 5 + 1500 steps on its own data mix, --max-crop 0: colour jitter only)
#        bash run.sh crop     (the same with the default crops, --max-crop 0.1: the control)
# Same data, seed and steps for both (not the same batches: the crop draws change the random stream).
#        bash run.sh res96    (the crop run at 96 px input: capacity / resolution; version 5's position embeddings
#                              interpolated; about 25 samples/s on 2 cores, so over an hour of training)
# Resumable: rerun after a kill. About 20-30 min of training, 8-10 min of episodes (first 50 easy, 50 medium).
set -euo pipefail
TAG=${1:?usage: run.sh nocrop|crop|res96}
HERE=models/pignav-sim-apt0/eval/crop
V5=runs/pignav-sim-apt0-v5
if [ ! -f $V5/model.safetensors ]; then  # version 5 from git, so a later bundle does not change the start
  mkdir -p $V5
  git show a5bc6fa:models/pignav-sim-apt0/config.json > $V5/config.json
  git show a5bc6fa:models/pignav-sim-apt0/model.safetensors > $V5/model.safetensors
fi
V4=runs/pignav-sim-apt0-v4
if [ ! -f $V4/model.safetensors ]; then
  mkdir -p $V4
  git show 609726d:models/pignav-sim-apt0/config.json > $V4/config.json
  git show 609726d:models/pignav-sim-apt0/model.safetensors > $V4/model.safetensors
fi
bash models/pignav-sim-apt0/eval/context/data_onpolicy.sh $V4   # version 5's data (if missing)
IMG=""
case $TAG in nocrop) C=0 ;; crop) C=0.1 ;; res96) C=0.1; IMG="--image-size 96" ;;
  *) echo "usage: run.sh nocrop|crop|res96" >&2; exit 2 ;; esac
OUT=runs/crop_$TAG
RESUME=""
[ -f $OUT/last/trainer_state.json ] && RESUME="--resume"
[ -f $OUT/done ] || { pignav train --data data/ctx_neargoal_g --data data/ctx_neargoal_g --data data/ctx_neargoal_g \
  --data data/ctx_neargoal_g --data data/ctx_neargoal_d --data data/ctx_neargoal_d --data data/ctx_onpolicy \
  --data data/ctx_onpolicy --data data/ctx_onpolicy --data data/ctx_collide --data data/ctx_collide \
  --data data/ctx_collide --data data/turn_cl --data data/branch_cl --init $V5 \
  --out $OUT --epochs 1 --steps-per-epoch 1500 --batch-size 64 --lr 1e-4 --warmup-steps 100 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 250 --seed 181 --max-crop $C \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 $IMG $RESUME && touch $OUT/done; }
cp $OUT/log.jsonl $HERE/${TAG}_log.jsonl
for L in easy medium; do
  [ -f $HERE/eval_${TAG}_${L}_s0.json ] || pignav-demo eval --model $OUT/last --scene 0 --level $L --episodes 50 \
    --json $HERE/eval_${TAG}_${L}_s0.json
done
[ -f $HERE/diagnose_$TAG.json ] || python -m pignav_demo.diagnose --model $OUT/last --goal-range 1.5 4 \
  --json $HERE/diagnose_$TAG.json
echo run.sh $TAG done
