#!/usr/bin/env bash
# Session 32: run_pose_weights.sh's model in closed loop, in the three unseen layouts (scenes 1000-1002, 50 episodes a
# level, as session 29's cross-view model was measured: eval/crossview/eval_xview_sS.json), one thread each side by
# side (the same thread count gives the same numbers). Run from the repository root after run_pose_weights.sh;
# RUN=runs/zs_pair_pw_nofar/last TAG=pwnofar for the ablation (run_pose_weights_nofar.sh).
set -euo pipefail
HERE=models/pignav-sim/eval/pair
RUN=${RUN:-runs/zs_pair_pw/last}
TAG=${TAG:-pw}
for s in 1000 1001 1002; do
  [ -f $HERE/eval_${TAG}_s$s.json ] || OMP_NUM_THREADS=1 pignav-demo eval --model $RUN --scene $s --level all \
    --episodes 50 --json $HERE/eval_${TAG}_s$s.json --quiet &
done
wait
TAG=$TAG python - <<'PY'
import json, os
for s in (1000, 1001, 1002):
    d = json.load(open(f"models/pignav-sim/eval/pair/eval_{os.environ['TAG']}_s{s}.json"))["levels"]
    print(s, " / ".join(f"{d[k]['sr']:.2f}" for k in ("easy", "medium", "hard")))
PY
