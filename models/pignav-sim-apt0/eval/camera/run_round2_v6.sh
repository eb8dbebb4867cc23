#!/usr/bin/env bash
# Session 24: a second DAgger round for version 6 (the bundled rear-camera model), built from the committed weights
# alone, because data/ and runs/ do not survive a change of machine (run_contact2.sh needs session 19's data and
# run_contact.sh's chain, about 5 h to rebuild here). Its own rollouts through its camera, relabelled by the
# clearance-keeping expert (hand-overs at its first 4 blocked moves, at random steps, near the goal: run_onpolicy.sh's
# three kinds, at 60 % of their size), the rear camera's expert data again (run.sh's command), 2,000 new contact
# starts (a new seed), then 1500 steps from version 6 on all of it, with version 5's look-alike negatives for the
# distance head (version 6 calls 14-16 % of far goals near: eval/v6/map_scores_hard_s0.json); then the policy alone
# on the benchmark's first 50 episodes of each level, into eval/r2v6/ under bundle_checks.sh's name, compared
# episode by episode with version 6 (eval/v6/eval_apt0_s0.json) under compare_versions.sh's name.
# Usage: bash models/pignav-sim-apt0/eval/camera/run_round2_v6.sh   (resumable; session 24, 2-core AMD EPYC with
# AVX2 only: rollouts 13 min, expert and contact data 9, training 23, evaluation 7)
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/camera
source $HERE/finetune.sh
M=models/pignav-sim-apt0
need_v6 run_round2_v6.sh
r2v6_data
OUT=runs/r2v6
r2v6_mix
LOG=$HERE/r2v6_log.jsonl cam_finetune $OUT $M 193 1500 "${R2V6_DATA[@]}" --negative-prob 0.2 --negative-min-distance 3 \
  --negative-max-distance 8
alone_vs_v6 $OUT/last $M/eval/r2v6
echo "round 2 from version 6 done"
