#!/usr/bin/env bash
# Session 32: matching first, and kept. run_pretext_init.sh's pair model learned the yaw between two views on far turn
# pairs (stem_probe.py stack, 600 steps), then lost it within 1500 steps of navigation (held-out yaw 13.7 -> 34.9 deg,
# constant) and never steered. Here the same start and the same navigation mix, plus the far turn pairs themselves
# as about a fifth of every epoch: data/rot20_far is a view of data/rot20 whose samples are each turn's first three
# frames against its last ("sample_frames": 3, "goal": "end"; models/pignav-sim-apt0/eval/first_frames_view.py),
# given 8 times. 3 x 500 steps (one schedule over 1500, as run_pretext_init.sh's one epoch), so the yaw of unseen
# turns (yaw_error.py) and steering agreement (diagnose) in unseen scenes 1000 and 1001 and training scene 5 are read
# every 500 steps (the validation losses are not comparable with run_pretext_init.sh's: a fifth of the held-out pairs
# are far turns here too). Needs run.sh's data. Run from the repository root; about 13 + 33 + 8 min on the 2-core AMD; stages
# skip when done (training resumes from its last checkpoint).
set -euo pipefail
HERE=models/pignav-sim/eval/pair
PRE=runs/pair_pretext
RUN=runs/zs_pair_kept
[ -f $PRE/model.safetensors ] || python models/pignav-sim/eval/matching/stem_probe.py stack 600 \
  $HERE/pretext_stack_far_s32.json far $PRE
python models/pignav-sim-apt0/eval/first_frames_view.py data/rot20 data/rot20_far --sample-frames 3 --goal-end
FAR=$(for k in $(seq 1 8); do printf -- "--data data/rot20_far "; done)
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview --data data/zs_inview --data data/zs_expert --data data/rot20 \
  $FAR --init $PRE --out $RUN --epochs 3 --steps-per-epoch 500 --batch-size 64 --lr 3e-4 --warmup-steps 100 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 312 --bf16 off $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log_matching_kept.jsonl
for k in 1 2 3; do
  ck=$(printf epoch_%03d $k)
  [ -f $HERE/yaw_kept_$ck.json ] || python models/pignav-sim/eval/matching/yaw_error.py $RUN/$ck data/rot_unseen \
    $HERE/yaw_kept_$ck.json > /dev/null
  for s in 1000 1001 5; do
    [ -f $HERE/diagnose_kept_${ck}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/$ck --scene $s --n 24 \
      --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_kept_${ck}_s$s.json > /dev/null
  done
done
