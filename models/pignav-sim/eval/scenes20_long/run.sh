#!/usr/bin/env bash
# Session 30: does the many-scene model start to steer with a longer budget? Session 29's twenty-scene run
# (models/pignav-sim/eval/scenes20/run.sh, 2000 steps from pignav-sim v1, no steering) continued for 6 x 1000 more
# steps on the same data and loss (a fresh warm-up + cosine schedule, 8000 steps in all). Scene 0's model first
# steered after about 14,500 steps on its one apartment. After each 1000 steps, steering agreement in training scene 5
# and unseen scene 1000 (pairs 1.5-4 m; the in_view columns) is measured beside the training, one thread; at the end,
# the benchmark (policy alone, 50 episodes a level) in scenes 5 and 1000.
# Needs session 29's twenty-scene run (runs/zs_20scenes/last) and its data views. Run from the repository root. About
# 95 min of training and 15 min of evaluation on the 2-core AMD; stages skip when done, training resumes.
set -euo pipefail
HERE=models/pignav-sim/eval/scenes20_long
RUN=runs/zs_20long
EPOCHS=${EPOCHS:-6}
[ -f runs/zs_20scenes/last/model.safetensors ] || { echo "needs runs/zs_20scenes/last: bash models/pignav-sim/eval/scenes20/run.sh" >&2; exit 1; }
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
diagnose_epochs() {  # steering agreement of each finished epoch, once
  for k in $(seq 1 $EPOCHS); do
    ck=$(printf epoch_%03d $k)
    [ -f $RUN/$ck/model.safetensors ] || continue
    for s in 5 1000; do
      [ -f $HERE/diagnose_${ck}_s$s.json ] || OMP_NUM_THREADS=1 python -m pignav_demo.diagnose --model $RUN/$ck \
        --scene $s --n 24 --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_${ck}_s$s.json > /dev/null
    done
  done
}
if [ ! -f $RUN/done ]; then
  pignav train --data data/zs_inview20 --data data/zs_inview20 --data data/zs_expert20 \
    --init runs/zs_20scenes/last --out $RUN --epochs $EPOCHS --steps-per-epoch 1000 --batch-size 64 --lr 3e-4 \
    --warmup-steps 100 --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
    --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 301 $RESUME &
  TRAIN=$!
  while kill -0 $TRAIN 2> /dev/null; do diagnose_epochs; sleep 60; done
  wait $TRAIN && touch $RUN/done
fi
cp $RUN/log.jsonl $HERE/log.jsonl
diagnose_epochs
for s in 5 1000; do
  [ -f $HERE/eval_20long_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model $RUN/last --scene $s --level all \
    --episodes 50 --json $HERE/eval_20long_s$s.json --quiet &
done
wait
for s in 5 1000; do
  python -m pignav_demo.diagnose --in-view $HERE/eval_20long_s$s.json --json $HERE/in_view_eval_20long_s$s.json > /dev/null
done
