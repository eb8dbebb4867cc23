#!/usr/bin/env bash
# Session 14: the many-scene model with the near waypoints weighted up (--waypoint-weights 1 + 30/k^2, scaled to
# sum to 10 so the waypoints term keeps its share against the other heads: apt0's run.sh wpn; run in session 15: no
# steering, the same closed-loop rates as runs/pre2, docs/training.md "Session 15"). Session 11's
# runs/pre2 (built by models/pignav-sim/eval/pre2/run.sh) learned no goal-conditioned steering: open loop it scored
# what "always straight ahead" does. This continues it for 3000 steps on the same data (scenes 1-199, never 0 or
# >= 1000) with the weights, then measures open-loop steering in an unseen layout and a training scene, and then
# the three unseen layouts in closed loop (OPEN_LOOP_ONLY=1 stops after the open-loop check: look at it first).
# Resumable. About 25-50 min of training on 2 cores, 2 min open loop, 13 min closed loop.
set -euo pipefail
HERE=models/pignav-sim/eval/wpweights
[ -f runs/pre2/done ] || bash models/pignav-sim/eval/pre2/run.sh
RESUME=""
[ -f runs/pre_wp/last/trainer_state.json ] && RESUME="--resume"
[ -f runs/pre_wp/done ] || { pignav train --data data/pre_turn --data data/pre_branch --data data/pre_expert \
  --data data/pre_onpolicy --data data/pre_onpolicy --init runs/pre2/last --out runs/pre_wp \
  --epochs 1 --steps-per-epoch 3000 --batch-size 64 --lr 3e-4 --warmup-steps 200 --max-goal-frames 16 \
  --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 250 --seed 82 \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 $RESUME && touch runs/pre_wp/done; }
cp runs/pre_wp/log.jsonl $HERE/pre_wp_log.jsonl
for s in 1000 5; do
  [ -f $HERE/diagnose_pre_wp_s$s.json ] || python -m pignav_demo.diagnose --model runs/pre_wp/last --scene $s \
    --goal-range 1.5 4 --json $HERE/diagnose_pre_wp_s$s.json
done
[ "${OPEN_LOOP_ONLY:-0}" = 1 ] && exit 0
for s in 1000 1001 1002; do
  [ -f $HERE/eval_pre_wp_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model runs/pre_wp/last --scene $s \
    --level all --episodes 50 --json $HERE/eval_pre_wp_s$s.json --quiet &
done
wait
echo run.sh done
