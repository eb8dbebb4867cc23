#!/usr/bin/env bash
# Session 33: the bundled pignav-sim (version 3 then, version 4 since session 34) with the demo's guard between policy and motion (as `pignav-demo
# serve` drives it by default), in the unseen layouts 1000-1002, 50 episodes a level (the episodes of eval_dag1_sS.json,
# which ran without it), one thread each side by side. Run from the repository root; about 12 min on 2 cores.
# the same with a random policy (a random heading within +-60 deg each step) behind the guard: what the guard does
# alone (MODEL=random bash .../run_guard.sh writes eval_random_guard_sS.json)
set -euo pipefail
HERE=models/pignav-sim/eval/dagger
MODEL=${MODEL:-pignav-sim}
TAG=${TAG:-$([ "$MODEL" = pignav-sim ] && echo v4 || echo "$MODEL")}   # v3 in session 33 (TAG=v3 with version 3)
bash $HERE/eval_unseen.sh $MODEL $HERE/eval_${TAG}_guard --guard
echo DONE
