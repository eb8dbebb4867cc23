#!/usr/bin/env bash
# Session 39: one on-policy round (DAgger-style relabelling) of the fine-tuned many-scene model, as version 6's second
# stage was of its first: MODEL (default runs/ftv4x/last, run.sh's FROM=runs/ftv4 TAG=ftv4x EPOCHS=6) drives in scene
# 0 through its own camera, and the clearance-keeping expert takes over (at its first 4 blocked moves; at 4 random
# steps 2-40; near the goal), each drive capped at 16 frames: version 6's round with R percent of its rollouts
# (default 50: 250 / 150 / 100 of its 500 / 300 / 200; other seeds). Then 1500 steps from MODEL on run.sh's mix plus
# these (collide and random-step drives x3, near-goal x2, as version 6's round weighted them), run.sh's options, and
# the card's closed-loop benchmark in scene 0 into eval/ftv4/eval_TAG_s0.json. Resumable as run.sh is.
# Run from the repository root, after run.sh's data exist:   bash models/pignav-sim-apt0/eval/ftv4/run_onpolicy.sh
# A second round (session 39): MODEL=runs/ftv4op/last TAG=ftv4op2 OSEED=381 EXTRA=data/op_ftv4op: that model's
# rollouts (other task seeds), trained on the mix plus both rounds' drives (EXTRA: earlier rounds' prefixes, each
# weighted as this round's).
# Session 41: TRAIN="--negative-prob 0.2 --negative-min-distance 3 --negative-max-distance 8" trains with version
# 4's look-alike negatives for the distance head (the map's measuring stick).
set -euo pipefail
source models/pignav-sim-apt0/eval/ftv4/recipe.sh   # HERE, N, FIRST, C, t, rep, MIX, finetune
MODEL=${MODEL:-runs/ftv4x/last}
TAG=${TAG:-ftv4op}
R=${R:-50}
OSEED=${OSEED:-371}   # rollout seeds OSEED, +1, +3 (collisions, random steps, near goal)
SEED=${SEED:-192}     # training seed
EXTRA=${EXTRA:-}      # earlier rounds' data prefixes (data/op_TAG), space-separated
TRAIN=${TRAIN:-}      # more pignav train options, e.g. the look-alike negatives (session 41)
for d in data/cam_rear $C ${C}_first; do
  [ -f $d/dataset.json ] || { echo "missing $d: run $HERE/run.sh first" >&2; exit 2; }
done
P=data/op_$TAG
ON="pignav-demo onpolicy --model $MODEL --scene 0 --max-frames 16 --workers 2 --quiet --resume --clearance-weight 3 \
  --preferred-clearance 0.3"
[ -f ${P}_collide/dataset.json ] || { t ${P}_collide; $ON --rollouts $((500 * R / 100)) --handovers 4 \
  --handover-at collision --resume-after 3 --seed $OSEED --out ${P}_collide; }
[ -f ${P}_onpolicy/dataset.json ] || { t ${P}_onpolicy; $ON --rollouts $((300 * R / 100)) --handovers 4 \
  --min-steps 2 --max-steps 40 --seed $((OSEED + 1)) --out ${P}_onpolicy; }
[ -f ${P}_neargoal/dataset.json ] || { t ${P}_neargoal; $ON --rollouts $((200 * R / 100)) --handovers 6 \
  --handover-at near-goal --min-length 2 --max-length 6 --max-steps 60 --seed $((OSEED + 3)) --out ${P}_neargoal; }
ops() { rep "$1"_collide 3; rep "$1"_onpolicy 3; rep "$1"_neargoal 2; }
OPS="$(ops $P)"
for e in $EXTRA; do
  [ -f ${e}_collide/dataset.json ] || { echo "missing ${e}_collide (EXTRA names data/op_TAG prefixes)" >&2; exit 2; }
  OPS="$OPS $(ops $e)"
done
finetune $TAG 3 $SEED $MIX $OPS --init $MODEL $TRAIN
