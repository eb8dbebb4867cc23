#!/usr/bin/env bash
# Session 33: DAgger for the zero-shot model. Version 2 spends about 90 % of its moves in unseen scenes blocked
# (eval_v2_s1000.json: 3,737 blocked moves in 50 easy episodes of 82 steps): it drives into walls it never saw the
# expert near, as pignav-sim-apt0 did before its on-policy rounds (docs/training.md, sessions 3, 7, 15). Here the
# policy MODEL drives in scenes 1-199 (never 0, never >= 1000) and the clearance-keeping expert takes over where it
# is blocked (collision), at random steps (steps) and near the goal (near-goal); each drive from there is at most 16
# frames. Then 1500 steps from INIT on version 2's data plus these drives (each folder repeated 3 times), version
# 2's loss (pose weights 1,2,25,25), lr 1e-4; then the checks of run_pose_weights.sh and closed loop in scenes
# 1000-1002 (50 episodes a level, as eval_v2_sS.json). Needs version 2's data (the card's commands) and
# data/rot20_far (run_pose_weights.sh makes it). Run from the repository root.
#   R=1 bash models/pignav-sim/eval/dagger/run.sh   # round 1, as session 33 ran it: models/pignav-sim held version 2
#   (version 3 since: to rerun round 1 give MODEL=INIT=version 2's folder, runs/zs_pair_pw/last or one restored from git)
#   R=0 INIT=... bash models/pignav-sim/eval/dagger/run.sh   # control: the same 1500 steps without on-policy data
#   R=2 MODEL=runs/zs_dag1/last INIT=runs/zs_dag1/last PREV="data/zs_dag1" bash ...   # round 2 (adds round 1's data)
# TAG (default dag$R) names the run (runs/zs_TAG) and the result files; EXTRA holds more --data options (session 34's
# contact starts, eval/contact/run.sh); PREV's data is kept with R=0 too (R=0 PREV=data/zs_dag1 INIT=version 3 is
# version 3's own mix for 1500 more steps).
set -euo pipefail
HERE=${HERE:-models/pignav-sim/eval/dagger}   # where the result files go
R=${R:-1}
MODEL=${MODEL:-models/pignav-sim}
INIT=${INIT:-models/pignav-sim}
PREV=${PREV:-}          # earlier rounds' data prefixes (data/zs_dagN), kept in the mix
BF16=${BF16:-auto}
SEED=${SEED:-531}     # the same for every arm
TAG=${TAG:-dag$R}
EXTRA=${EXTRA:-}
RUN=runs/zs_$TAG
CL="--clearance-weight 3 --preferred-clearance 0.3"
SCENES=$(for s in $(seq 1 199); do printf -- "--scene %d " "$s"; done)
DAG=""
if [ "$R" != 0 ]; then
  ON="pignav-demo onpolicy --model $MODEL $SCENES --max-frames 16 --workers 2 --quiet $CL"
  D=data/zs_dag$R
  [ -f ${D}_collide/dataset.json ] || $ON --rollouts 10 --handovers 4 --handover-at collision --max-length 8 \
    --out ${D}_collide --seed $((510 + 10 * R))
  [ -f ${D}_steps/dataset.json ] || $ON --rollouts 3 --handovers 4 --min-steps 2 --max-steps 40 --max-length 8 \
    --out ${D}_steps --seed $((511 + 10 * R))
  [ -f ${D}_near/dataset.json ] || $ON --rollouts 2 --handovers 6 --handover-at near-goal --min-length 2 \
    --max-length 6 --max-steps 60 --out ${D}_near --seed $((512 + 10 * R))
  PREV="$D $PREV"
fi
for p in $PREV; do
  for k in collide steps near; do DAG="$DAG --data ${p}_$k --data ${p}_$k --data ${p}_$k"; done
done
FAR=$(printf -- '--data data/rot20_far %.0s' 1 2 3 4 5 6 7 8)
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview --data data/zs_inview --data data/zs_expert --data data/rot20 \
  $FAR $DAG $EXTRA --init $INIT --out $RUN --epochs 3 --steps-per-epoch 500 --batch-size 64 --lr 1e-4 --warmup-steps 100 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --pose-weights 1,2,25,25 \
  --save-every 250 --seed $SEED --bf16 $BF16 $RESUME && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log_$TAG.jsonl
python models/pignav-sim/eval/matching/yaw_error.py $RUN/last data/rot_unseen $HERE/yaw_$TAG.json > /dev/null
for s in 1000 1001 5; do
  [ -f $HERE/diagnose_${TAG}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/last --scene $s --n 24 \
    --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_${TAG}_s$s.json > /dev/null
done
bash models/pignav-sim/eval/dagger/eval_unseen.sh $RUN/last $HERE/eval_$TAG
echo DONE
