#!/usr/bin/env bash
# Session 33: the bundled pignav-sim (version 3) with the demo's guard between policy and motion (as `pignav-demo
# serve` drives it by default), in the unseen layouts 1000-1002, 50 episodes a level (the episodes of eval_dag1_sS.json,
# which ran without it), one thread each side by side. Run from the repository root; about 12 min on 2 cores.
# the same with a random policy (a random heading within +-60 deg each step) behind the guard: what the guard does
# alone (MODEL=random bash .../run_guard.sh writes eval_random_guard_sS.json)
set -euo pipefail
HERE=models/pignav-sim/eval/dagger
MODEL=${MODEL:-pignav-sim}
TAG=$([ "$MODEL" = pignav-sim ] && echo v3 || echo "$MODEL")
for s in 1000 1001 1002; do
  [ -f $HERE/eval_${TAG}_guard_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model $MODEL --guard --scene $s \
    --level all --episodes 50 --json $HERE/eval_${TAG}_guard_s$s.json --quiet &
done
wait
TAG=$TAG python - <<'PY'
import json, os
for s in (1000, 1001, 1002):
    d = json.load(open(f"models/pignav-sim/eval/dagger/eval_{os.environ['TAG']}_guard_s{s}.json"))["levels"]
    print(s, " / ".join(f"{d[k]['sr']:.2f} ({d[k]['collisions']})" for k in ("easy", "medium", "hard")))
PY
echo DONE
