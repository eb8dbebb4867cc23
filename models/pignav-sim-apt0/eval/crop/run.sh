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
source models/pignav-sim-apt0/eval/v5_finetune.sh   # V5, V5_MIX, V5_FT, eval_first50
IMG=()
case $TAG in nocrop) C=0 ;; crop) C=0.1 ;; res96) C=0.1; IMG=(--image-size 96) ;;
  *) echo "usage: run.sh nocrop|crop|res96" >&2; exit 2 ;; esac
OUT=runs/crop_$TAG
RESUME=()
[ -f $OUT/last/trainer_state.json ] && RESUME=(--resume)
[ -f $OUT/done ] || { pignav train "${V5_MIX[@]}" "${V5_FT[@]}" --out $OUT --max-crop $C "${IMG[@]}" "${RESUME[@]}" \
  && touch $OUT/done; }
cp $OUT/log.jsonl $HERE/${TAG}_log.jsonl
eval_first50 $OUT/last $HERE $TAG
[ -f $HERE/diagnose_$TAG.json ] || python -m pignav_demo.diagnose --model $OUT/last --goal-range 1.5 4 \
  --json $HERE/diagnose_$TAG.json
echo run.sh $TAG done
