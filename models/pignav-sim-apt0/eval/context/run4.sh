#!/usr/bin/env bash
# Session 13, follow-up of run3.sh (as run_first.sh followed run.sh): 1000 steps from runs/ctx3/last with the
# hand-over states weighted up, each seen three ways: with the frames the robot really saw before it (its first
# blocked move: data/ctx_collide_first, as session 12's), and as after one and two more blocked tries at the same
# pose (data/ctx_collide_b1, _b2: rows say "blocked_tries": 1 / 2, so the newest context frames are the
# observation itself). The expert's label is the same (it depends on the pose only).
# About 20 min of training on 2 cores, then open loop and 150 episodes.
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/context
[ -f data/ctx_collide_b1/dataset.json ] && [ -f data/ctx_collide_b2/dataset.json ] || python - <<'PY'
import json
from pathlib import Path
src = Path("data/ctx_collide")
for name, extra in (("ctx_collide_first", {}), ("ctx_collide_b1", {"blocked_tries": 1}),
                    ("ctx_collide_b2", {"blocked_tries": 2})):
    dst = Path("data") / name
    dst.mkdir(exist_ok=True)
    meta = json.loads((src / "dataset.json").read_text())
    for r in meta["trajectories"]:
        if not (dst / r["name"]).exists():
            (dst / r["name"]).symlink_to((src / r["name"]).resolve())
        r.update(sample_frames=1, **extra)
    (dst / "dataset.json").write_text(json.dumps(meta, indent=1))
PY
F=""; for i in $(seq 4); do F="$F --data data/ctx_collide_first --data data/ctx_collide_b1 --data data/ctx_collide_b2"; done
RESUME=""
[ -f runs/ctx4/last/trainer_state.json ] && RESUME="--resume"
[ -f runs/ctx4/done ] || { pignav train $F --data data/ctx_collide --data data/ctx_onpolicy --data data/turn_cl \
  --init runs/ctx3/last --out runs/ctx4 --epochs 1 --steps-per-epoch 1000 --batch-size 64 --lr 3e-4 \
  --warmup-steps 50 --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
  --save-every 250 --seed 72 $RESUME && touch runs/ctx4/done; }
[ -f $HERE/handover_fit_ctx4_val.json ] || python $HERE/handover_fit.py runs/ctx4/last runs/ctx3/last "$(bash models/pignav-sim-apt0/eval/version.sh 4)" \
  --split val --json $HERE/handover_fit_ctx4_val.json
[ -f $HERE/eval_ctx4_s0.json ] || pignav-demo eval --model runs/ctx4/last --level all --episodes 50 \
  --json $HERE/eval_ctx4_s0.json
python -m pignav_demo.diagnose --frozen $HERE/eval_ctx4_s0.json --json $HERE/stuck_eval_ctx4_s0.json
python -m pignav_demo.diagnose --compare models/pignav-sim-apt0/eval/eval_apt0_s0.json $HERE/eval_ctx4_s0.json \
  --json $HERE/compare_v4_ctx4_s0.json
echo run4.sh done
