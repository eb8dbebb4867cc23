#!/usr/bin/env bash
# The paper's two model insights tried on our data at equal budget (docs/insights.md).
# Three runs from random initialisation, identical except for the factor under test: same data, seed,
# steps, batch, learning-rate schedule; then the same checks on each (validation losses from the trainer's
# log, steering agreement with the expert from `python -m pignav_demo.diagnose`).
#   STEPS=600 bash docs/insights/run.sh        # about 4 min per run on 2 idle cores (data: see the model card of pignav-sim-apt0)
set -euo pipefail
STEPS=${STEPS:-1000}
OUT=${OUT:-runs/insights}
DATA=(--data data/turn_apt0 --data data/branch_apt0 --data data/sim_apt0)
COMMON=(--size tiny --image-size 64 --patch-size 8 --depth 4 --epochs 1 --steps-per-epoch "$STEPS"
        --batch-size 64 --lr 5e-4 --warmup-steps 100 --max-goal-frames 16 --seed 11)
mkdir -p "$OUT"
run() {  # name, extra args...
  local name=$1; shift
  if [ ! -f "$OUT/$name/last/model.safetensors" ]; then
    pignav train "${DATA[@]}" "${COMMON[@]}" --out "$OUT/$name" "$@" > "$OUT/$name.log" 2>&1
  fi
  python -m pignav_demo.diagnose --model "$OUT/$name/last" --scene 0 --pairs 128 --goal-range 1.5 4 --json "$OUT/$name/diagnose.json" \
    > /dev/null 2>&1
}
run early_all --fusion early
run late_all --fusion late
run early_waypoints --fusion early --heads waypoints
python docs/insights/table.py "$OUT"
