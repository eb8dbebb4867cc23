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
V5=runs/pignav-sim-apt0-v5
if [ ! -f $V5/model.safetensors ]; then  # version 5 from git, so a later bundle does not change the start
  mkdir -p $V5
  git show a5bc6fa:models/pignav-sim-apt0/config.json > $V5/config.json
  git show a5bc6fa:models/pignav-sim-apt0/model.safetensors > $V5/model.safetensors
fi
V4=runs/pignav-sim-apt0-v4
if [ ! -f $V4/model.safetensors ]; then
  mkdir -p $V4
  git show 609726d:models/pignav-sim-apt0/config.json > $V4/config.json
  git show 609726d:models/pignav-sim-apt0/model.safetensors > $V4/model.safetensors
fi
bash models/pignav-sim-apt0/eval/context/data_onpolicy.sh $V4   # version 5's data (if missing)
if [ ! -f data/contact_cl/dataset.json ]; then
  rm -rf data/contact_cl
  pignav-demo datagen --scene 0 --trajectories 5000 --out data/contact_cl --workers 2 --seed 191 \
    --clearance-weight 3 --contact-prob 1 --contact-gap 0.05 --recovery-prob 0 --max-length 8 --max-frames 10
fi
[ -f data/contact_cl_first/dataset.json ] || python - <<'PY'
import json
from pathlib import Path
src, dst = Path("data/contact_cl"), Path("data/contact_cl_first")
dst.mkdir(exist_ok=True)
meta = json.loads((src / "dataset.json").read_text())
for r in meta["trajectories"]:
    if not (dst / r["name"]).exists():
        (dst / r["name"]).symlink_to((src / r["name"]).resolve())
    r["sample_frames"] = 1  # only the contact state is an observation; the drive's frames stay targets
(dst / "dataset.json").write_text(json.dumps(meta, indent=1))
PY
OUT=runs/contact_$TAG
RESUME=""
[ -f $OUT/last/trainer_state.json ] && RESUME="--resume"
F=""; for i in $(seq 4); do F="$F --data data/contact_cl_first"; done
[ -f $OUT/done ] || { pignav train --data data/ctx_neargoal_g --data data/ctx_neargoal_g --data data/ctx_neargoal_g \
  --data data/ctx_neargoal_g --data data/ctx_neargoal_d --data data/ctx_neargoal_d --data data/ctx_onpolicy \
  --data data/ctx_onpolicy --data data/ctx_onpolicy --data data/ctx_collide --data data/ctx_collide \
  --data data/ctx_collide --data data/turn_cl --data data/branch_cl --data data/contact_cl $F --init $V5 \
  --out $OUT --epochs 1 --steps-per-epoch 1500 --batch-size 64 --lr 1e-4 --warmup-steps 100 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2 \
  --negative-min-distance 3 --negative-max-distance 8 --save-every 250 --seed 181 --max-crop 0.1 \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 $RESUME && touch $OUT/done; }
cp $OUT/log.jsonl $HERE/${TAG}_log.jsonl
for L in easy medium; do
  [ -f $HERE/eval_${TAG}_${L}_s0.json ] || pignav-demo eval --model $OUT/last --scene 0 --level $L --episodes 50 \
    --json $HERE/eval_${TAG}_${L}_s0.json
done
[ -f $HERE/pinned_${TAG}_s0.json ] || python -m pignav_demo.diagnose --model $OUT/last --pairs 0 --pinned 25 \
  --json $HERE/pinned_${TAG}_s0.json
[ -f $HERE/diagnose_$TAG.json ] || python -m pignav_demo.diagnose --model $OUT/last --goal-range 1.5 4 \
  --json $HERE/diagnose_$TAG.json
echo run.sh $TAG done
