#!/usr/bin/env bash
# Session 12, follow-up: can runs/ctx1 learn the blocked states when they are weighted up? 1000 steps
# from runs/ctx1/last with data/ctx_collide_first (symlinks to data/ctx_collide whose rows say "sample_frames": 1:
# only each drive's first frame, the hand-over state, is an observation) x12 beside a share of ctx1's mix.
# About 9 min of training on 2 cores; then the open-loop check on held-out drives (handover_fit.py --split val).
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/context
[ -f data/ctx_collide_first/dataset.json ] || python - <<'PY'
import json
from pathlib import Path
src, dst = Path("data/ctx_collide"), Path("data/ctx_collide_first")
dst.mkdir(exist_ok=True)
meta = json.loads((src / "dataset.json").read_text())
for r in meta["trajectories"]:
    if not (dst / r["name"]).exists():
        (dst / r["name"]).symlink_to((src / r["name"]).resolve())
    r["sample_frames"] = 1
(dst / "dataset.json").write_text(json.dumps(meta, indent=1))
PY
F=""; for i in $(seq 12); do F="$F --data data/ctx_collide_first"; done
RESUME=""
[ -f runs/ctx2/last/trainer_state.json ] && RESUME="--resume"
[ -f runs/ctx2/done ] || { pignav train $F --data data/ctx_collide --data data/ctx_onpolicy --data data/turn_cl \
  --init runs/ctx1/last --out runs/ctx2 --epochs 1 --steps-per-epoch 1000 --batch-size 64 --lr 3e-4 \
  --warmup-steps 50 --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --save-every 250 --seed 72 $RESUME && touch runs/ctx2/done; }
python $HERE/handover_fit.py runs/ctx2/last runs/ctx1/last "$(bash models/pignav-sim-apt0/eval/version.sh 4)" --split val --json $HERE/handover_fit_val.json
echo run_first.sh done
