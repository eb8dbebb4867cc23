#!/usr/bin/env bash
# Version 5's diagnostics (session 14; eval_apt0_s0.json, diagnose_s0.json and stuck_eval_apt0_s0.json are
# copies of ../wpweights/eval_wp_s0.json, diagnose_wp.json, stuck_eval_wp_s0.json: the same weights, run there): the same measurements as version 4's (model card, docs/navigation.md), on a
# candidate checkpoint, written here. Usage: bash models/pignav-sim-apt0/eval/v5/run.sh [MODEL]  (default: the
# bundled models/pignav-sim-apt0). Each file is skipped if it exists, so the script can be rerun after a kill.
# About 50 min on 2 cores (the map for the topomap rows is built once per checkpoint and cached).
set -euo pipefail
M=${1:-models/pignav-sim-apt0}
H=models/pignav-sim-apt0/eval/v5
run() { local out=$1; shift; [ -f "$out" ] || "$@" --json "$out"; }
run $H/eval_apt0_s0.json pignav-demo eval --model $M --scene 0 --level all --episodes 50
run $H/diagnose_s0.json python -m pignav_demo.diagnose --model $M --goal-range 1.5 4
run $H/stuck_eval_apt0_s0.json python -m pignav_demo.diagnose --frozen $H/eval_apt0_s0.json
run $H/headings_eval_apt0_s0.json python -m pignav_demo.diagnose --headings $H/eval_apt0_s0.json
run $H/compare_v4_v5_s0.json python -m pignav_demo.diagnose --compare models/pignav-sim-apt0/eval/eval_apt0_s0.json \
  $H/eval_apt0_s0.json
for L in easy medium hard; do
  run $H/guard_${L}_s0.json pignav-demo eval --model $M --scene 0 --level $L --episodes 50 --mode direct --guard
done
run $H/topomap_hard_s0.json pignav-demo eval --model $M --scene 0 --level hard --episodes 50 --mode topomap
run $H/topomap_medium_s0.json pignav-demo eval --model $M --scene 0 --level medium --episodes 50 --mode topomap
run $H/map_scores_hard_s0.json python -m pignav_demo.diagnose --model $M --map-scores 50 --level hard
run $H/near_goal_hard_s0.json python -m pignav_demo.diagnose --model $M --near-goal 50 --level hard
run $H/topomap_hard_s1.json pignav-demo eval --model $M --scene 0 --level hard --episodes 50 --mode topomap --seed 1
run $H/map_scores_hard_s1.json python -m pignav_demo.diagnose --model $M --map-scores 50 --level hard --seed 1
run $H/map_scores_medium_s0.json python -m pignav_demo.diagnose --model $M --map-scores 50 --level medium
run $H/routes_hard_s0.json python -m pignav_demo.diagnose --model $M --routes 50 --level hard
echo v5/run.sh done
