#!/usr/bin/env bash
# Session 19: contact states at scale. Every failed easy episode of version 5 pins itself at its first contact (a
# door jamb beside the route) and never leaves it; the on-policy rounds gave the model a few thousand such states
# (the previous policy's own pins), and it fitted them (25-41 deg open loop on held-out hand-overs) without
# carrying that to the states it pins itself in (79-86 deg from the expert's move there). `pignav-demo datagen
# --contact-prob 1` starts every drive touching an obstacle at a tight spot of a route, all over the apartment,
# and the expert drives out; `data/contact_cl_first` weights those first frames (the contact states) up.
# Usage: bash run.sh contact   (version 5 + 1500 steps on its own mix plus the contact data; the recipe of
#                               ../crop/run.sh crop, its control: same lr, seed, steps, crops)
# Resumable: rerun after a kill. About 15 min of data, 20-30 min of training, 10 min of episodes, 3 min of probes.
set -euo pipefail
TAG=${1:?usage: run.sh contact}
[ "$TAG" = contact ] || { echo "usage: run.sh contact" >&2; exit 2; }
HERE=models/pignav-sim-apt0/eval/contact
source models/pignav-sim-apt0/eval/v5_finetune.sh   # V5, V5_MIX, V5_FT, eval_first50
if [ ! -f data/contact_cl/dataset.json ]; then
  rm -rf data/contact_cl
  pignav-demo datagen --scene 0 --trajectories 5000 --out data/contact_cl --workers 2 --seed 191 \
    --clearance-weight 3 --contact-prob 1 --contact-gap 0.05 --recovery-prob 0 --max-length 8 --max-frames 10
fi
python models/pignav-sim-apt0/eval/first_frames_view.py data/contact_cl data/contact_cl_first   # the contact states alone
OUT=runs/contact_$TAG
RESUME=()
[ -f $OUT/last/trainer_state.json ] && RESUME=(--resume)
F=(--data data/contact_cl)
for i in 1 2 3 4; do F+=(--data data/contact_cl_first); done
[ -f $OUT/done ] || { pignav train "${V5_MIX[@]}" "${F[@]}" "${V5_FT[@]}" --out $OUT --max-crop 0.1 "${RESUME[@]}" \
  && touch $OUT/done; }
cp $OUT/log.jsonl $HERE/${TAG}_log.jsonl
eval_first50 $OUT/last $HERE $TAG
[ -f $HERE/pinned_${TAG}_s0.json ] || python -m pignav_demo.diagnose --model $OUT/last --pairs 0 --pinned 25 \
  --json $HERE/pinned_${TAG}_s0.json
[ -f $HERE/diagnose_$TAG.json ] || python -m pignav_demo.diagnose --model $OUT/last --goal-range 1.5 4 \
  --json $HERE/diagnose_$TAG.json
for L in easy medium; do
  python -m pignav_demo.diagnose --compare models/pignav-sim-apt0/eval/crop/eval_crop_${L}_s0.json \
    $HERE/eval_${TAG}_${L}_s0.json --json $HERE/compare_crop_${TAG}_${L}.json
done
[ -f $HERE/handover_fit_${TAG}_val.json ] || python models/pignav-sim-apt0/eval/context/handover_fit.py $OUT/last $V5 \
  --data data/contact_cl --split val --json $HERE/handover_fit_${TAG}_val.json   # held-out contact starts, open loop
for M in $V5 $OUT/last; do  # from contact starts along the benchmark's first 50 easy routes
  J=$HERE/escape_$( [ $M = $V5 ] && echo v5 || echo $TAG )_easy.json
  [ -f $J ] || python $HERE/escape_probe.py --model $M --json $J
done
echo run.sh $TAG done
