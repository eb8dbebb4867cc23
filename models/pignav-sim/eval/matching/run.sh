#!/usr/bin/env bash
# Ran on pignav-sim version 1: models/pignav-sim is version 2 since session 32 (restore version 1 with
# `git show 625ff5b^:models/pignav-sim/model.safetensors` and config.json, and point this script at it).
# Session 30: can this ViT learn to match two views at all? A pretext with nothing but matching in it: turns in place
# (make_rotations.py: 20 scenes x 100 spots, 10-60 deg in 8 steps, version 6's camera), the yaw between the first and
# last view read off the relative-pose head (yaw_error.py) in unseen scenes 1000-1002. First the navigation models
# as they are (they never saw a turn in place), then pignav-sim v1 trained 1000 steps on the turns alone with
# session 28's loss. Run from the repository root; about 25 min on the 2-core AMD (data ~8, training ~15); stages
# skip when done.
set -euo pipefail
HERE=models/pignav-sim/eval/matching
RUN=runs/rot20
[ -f data/rot20/dataset.json ] || python $HERE/make_rotations.py --scenes 1-20 --spots 100 --out data/rot20
[ -f data/rot_unseen/dataset.json ] || python $HERE/make_rotations.py --scenes 1000-1002 --spots 50 --seed 302 \
  --out data/rot_unseen
for ck in models/pignav-sim runs/zs_20scenes/last runs/zs_20long/last models/pignav-sim-apt0; do
  name=$(echo $ck | tr '/' '_')
  [ -e $ck/config.json ] || continue
  [ -f $HERE/yaw_$name.json ] || python $HERE/yaw_error.py $ck data/rot_unseen $HERE/yaw_$name.json > /dev/null
done
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/rot20 --init models/pignav-sim --out $RUN --epochs 1 \
  --steps-per-epoch 1000 --batch-size 64 --lr 3e-4 --warmup-steps 100 --max-goal-frames 8 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 303 $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log.jsonl
python $HERE/yaw_error.py $RUN/last data/rot_unseen $HERE/yaw_rot20.json
