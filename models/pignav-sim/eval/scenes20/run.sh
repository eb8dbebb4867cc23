#!/usr/bin/env bash
# Ran on pignav-sim version 1: models/pignav-sim is version 2 since session 32 (restore version 1 with
# `git show 625ff5b^:models/pignav-sim/model.safetensors` and config.json, and point this script at it).
# Session 29: is it the number of scenes? Session 28's recipe (goals in view, version 6's camera and loss, from
# pignav-sim v1, 2 x 1000 steps) on scenes 1-20 only instead of 1-199: the same data folders, viewed through symlinks.
# One scene (apt0) trains a model that steers; 199 train one that outputs the mean action (sessions 11, 15, 28, and
# 29's cross-view run). Steering agreement in training scene 5 and unseen 1000, benchmark in scene 5 and 1000.
# Needs session 28's data (models/pignav-sim/eval/inview/run.sh). Run from the repository root. About 35 min of
# training and 15 min of evaluation on the 2-core AMD; stages skip when done.
set -euo pipefail
HERE=models/pignav-sim/eval/scenes20
RUN=runs/zs_20scenes
for src in zs_inview zs_expert; do
  [ -f data/${src}20/dataset.json ] || python - "$src" <<'PY'
import json, os, sys
from pathlib import Path
src = Path("data") / sys.argv[1]
dst = Path(f"{src}20")
meta = json.loads((src / "dataset.json").read_text())
rows = [r for r in meta["trajectories"] if 1 <= r["scene"] <= 20]
dst.mkdir(exist_ok=True)
for r in rows:
    link = dst / r["name"]
    if not link.exists():
        os.symlink(os.path.abspath(src / r["name"]), link)
meta.update(trajectories=rows, scenes=list(range(1, 21)), num_frames=sum(r["frames"] for r in rows),
            note=f"scenes 1-20 of {src}, as symlinks")
(dst / "dataset.json").write_text(json.dumps(meta, indent=1))
print(dst, len(rows), "trajectories")
PY
done
RESUME=""
[ -f $RUN/last/trainer_state.json ] && RESUME="--resume"
[ -f $RUN/done ] || { pignav train --data data/zs_inview20 --data data/zs_inview20 --data data/zs_expert20 \
  --init models/pignav-sim --out $RUN --epochs 2 --steps-per-epoch 1000 --batch-size 64 --lr 3e-4 --warmup-steps 200 \
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --save-every 250 --seed 281 $RESUME \
  && touch $RUN/done; }
cp $RUN/log.jsonl $HERE/log.jsonl
for ck in epoch_001 epoch_002; do
  for s in 5 1000; do
    [ -f $HERE/diagnose_${ck}_s$s.json ] || python -m pignav_demo.diagnose --model $RUN/$ck --scene $s --n 24 \
      --pairs 128 --goal-range 1.5 4 --json $HERE/diagnose_${ck}_s$s.json
  done
done
for s in 5 1000; do
  [ -f $HERE/eval_20scenes_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model $RUN/last --scene $s --level all \
    --episodes 50 --json $HERE/eval_20scenes_s$s.json --quiet &
done
wait
