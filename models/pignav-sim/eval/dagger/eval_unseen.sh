#!/usr/bin/env bash
# Session 33: a checkpoint in closed loop in the three unseen layouts (scenes 1000-1002, 50 episodes a level, episode
# seed 0), one thread each side by side (the same thread count gives the same numbers), writing PREFIX_sS.json (kept
# if there), then SR (blocked moves) per level. Extra arguments go to `pignav-demo eval` (e.g. --guard).
#   bash models/pignav-sim/eval/dagger/eval_unseen.sh MODEL PREFIX [EVAL_ARGS...]
set -euo pipefail
MODEL=$1 PREFIX=$2
shift 2
for s in 1000 1001 1002; do
  [ -f ${PREFIX}_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model $MODEL --scene $s --level all \
    --episodes 50 --json ${PREFIX}_s$s.json --quiet "$@" &
done
wait
PREFIX=$PREFIX python - <<'PY'
import json, os
for s in (1000, 1001, 1002):
    d = json.load(open(f"{os.environ['PREFIX']}_s{s}.json"))["levels"]
    print(s, " / ".join(f"{d[k]['sr']:.2f} ({d[k]['collisions']})" for k in ("easy", "medium", "hard")))
PY
