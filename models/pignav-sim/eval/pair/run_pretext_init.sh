#!/usr/bin/env bash
# Session 31: matching first, then navigation. run.sh's pair model, trained on navigation from random weights, learned
# forward distance but no steering and no yaw in 2000 steps: in navigation pairs (and in the trainer's turn pairs)
# the lateral signal is small. Here the pair model first learns the yaw on far turn pairs (stem_probe.py stack, 600
# steps; the pretext it learns), then the same navigation mix as run.sh for 1500 steps from there. Then steering
# agreement (diagnose) in unseen scenes 1000 and 1001 and training scene 5, and the yaw of unseen turns (yaw_error.py).
# Needs run.sh's data. Run from the repository root; about 13 + 33 + 4 min on the 2-core AMD; stages skip when done.
set -euo pipefail
HERE=models/pignav-sim/eval/pair
PRE=runs/pair_pretext
RUN=runs/zs_pair_pre
[ -f $PRE/model.safetensors ] || python models/pignav-sim/eval/matching/stem_probe.py stack 600 \
  $HERE/pretext_stack_far.json far $PRE
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview --data data/zs_inview --data data/zs_expert --data data/rot20 \
  --init $PRE --out $RUN --epochs 1 --steps-per-epoch 1500 --batch-size 64 --lr 3e-4 --warmup-steps 100 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 312 --bf16 off $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log_pretext_init.jsonl
for ck in $PRE $RUN/last; do
  tag=$([ $ck = $PRE ] && echo pretext || echo pretext_init)
  [ -f $HERE/yaw_$tag.json ] || python models/pignav-sim/eval/matching/yaw_error.py $ck data/rot_unseen \
    $HERE/yaw_$tag.json > /dev/null
  for s in 1000 1001 5; do
    [ -f $HERE/diagnose_${tag}_s$s.json ] || python -m pignav_demo.diagnose --model $ck --scene $s --n 24 \
      --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_${tag}_s$s.json > /dev/null
  done
done
