#!/usr/bin/env bash
# Session 32, an ablation of run_pose_weights.sh: the same pose weights (--pose-weights 1,2,25,25), start, schedule and
# seed, without the far turn pairs (data/rot20_far): run_pretext_init.sh's data and start with the weighted loss.
# Is the weighting enough to keep the matching and to steer, or do the far pairs matter? The same checks every 500
# steps. Needs run_pose_weights.sh's pretext checkpoint (runs/pair_pretext). Run from the repository root; about
# 20 + 5 min on session 32's 2-core AMD (AVX-512).
set -euo pipefail
HERE=models/pignav-sim/eval/pair
PRE=runs/pair_pretext
RUN=runs/zs_pair_pw_nofar
[ -f $PRE/model.safetensors ] || { echo "$PRE missing: run run_pose_weights.sh first" >&2; exit 1; }
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview --data data/zs_inview --data data/zs_expert --data data/rot20 \
  --init $PRE --out $RUN --epochs 3 --steps-per-epoch 500 --batch-size 64 --lr 3e-4 --warmup-steps 100 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --pose-weights 1,2,25,25 \
  --save-every 250 --seed 312 --bf16 off $RESUME && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log_pose_weights_nofar.jsonl
for k in 1 2 3; do
  ck=$(printf epoch_%03d $k)
  [ -f $HERE/yaw_pwnofar_$ck.json ] || python models/pignav-sim/eval/matching/yaw_error.py $RUN/$ck data/rot_unseen \
    $HERE/yaw_pwnofar_$ck.json > /dev/null
  for s in 1000 1001 5; do
    [ -f $HERE/diagnose_pwnofar_${ck}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/$ck --scene $s \
      --n 24 --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_pwnofar_${ck}_s$s.json > /dev/null
  done
done
