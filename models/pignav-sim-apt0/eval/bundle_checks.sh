#!/usr/bin/env bash
# The checks a candidate for the bundled pignav-sim-apt0 passes through before it is bundled (version 4's set:
# docs/navigation.md, docs/training.md): the policy alone, with the guard per level, through the map stack at medium
# and hard (two episode seeds), the map's localisation scores, route lengths, the final approach and the
# open-loop diagnostic. Each JSON is skipped if it exists, so the script resumes after a kill.
# Usage: bash models/pignav-sim-apt0/eval/bundle_checks.sh MODEL OUTDIR
#   e.g. bash models/pignav-sim-apt0/eval/bundle_checks.sh runs/r2/last models/pignav-sim-apt0/eval/v5
# About 80 min on 2 cores (guard 2-4 min a level, map runs 10-13 min, --map-scores 5-7 min each).
set -euo pipefail
M=${1:?usage: bundle_checks.sh MODEL OUTDIR}
D=${2:?usage: bundle_checks.sh MODEL OUTDIR}
mkdir -p "$D"
run() { local out=$1; shift; [ -f "$D/$out" ] || "$@" --json "$D/$out"; }
run eval_apt0_s0.json pignav-demo eval --model "$M" --scene 0 --level all --episodes 50
for L in easy medium hard; do
  run guard_${L}_s0.json pignav-demo eval --model "$M" --scene 0 --level $L --episodes 50 --mode direct --guard
done
run topomap_medium_s0.json pignav-demo eval --model "$M" --scene 0 --level medium --episodes 50 --mode topomap
run topomap_hard_s0.json pignav-demo eval --model "$M" --scene 0 --level hard --episodes 50 --mode topomap
run topomap_hard_s1.json pignav-demo eval --model "$M" --scene 0 --level hard --episodes 50 --mode topomap --seed 1
run map_scores_hard_s0.json python -m pignav_demo.diagnose --model "$M" --map-scores 50 --level hard
run map_scores_hard_s1.json python -m pignav_demo.diagnose --model "$M" --map-scores 50 --level hard --seed 1
run map_scores_medium_s0.json python -m pignav_demo.diagnose --model "$M" --map-scores 50 --level medium
run routes_hard_s0.json python -m pignav_demo.diagnose --model "$M" --routes 50 --level hard
run near_goal_hard_s0.json python -m pignav_demo.diagnose --model "$M" --near-goal 50 --level hard
run diagnose_s0.json python -m pignav_demo.diagnose --model "$M" --goal-range 1.5 4
run stuck_eval_apt0_s0.json python -m pignav_demo.diagnose --frozen "$D/eval_apt0_s0.json"
echo bundle checks done: "$D"
