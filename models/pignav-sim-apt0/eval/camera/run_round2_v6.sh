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
CAM="--camera-hfov 120 --camera-forward -0.35"
R=data/r2v6
cam_onpolicy $M ${R}_collide --rollouts 300 --handovers 4 --handover-at collision --resume-after 3 --seed 301
cam_onpolicy $M ${R}_onpolicy --rollouts 180 --handovers 4 --min-steps 2 --max-steps 40 --seed 302
cam_onpolicy $M ${R}_neargoal_d --rollouts 120 --handovers 6 --handover-at near-goal --min-length 2 \
  --max-length 6 --max-steps 60 --seed 304
E=data/cam_rear
[ -f $E/dataset.json ] || { rm -rf $E; pignav-demo datagen --scene 0 --trajectories 400 --seed 171 \
  --clearance-weight 3 --recovery-prob 0.5 --max-length 8 --max-frames 40 --workers 2 --quiet $CAM --out $E; }
C=data/contact_rear3
if [ ! -f $C/dataset.json ]; then
  rm -rf $C
  pignav-demo datagen --scene 0 --trajectories 2000 --out $C --workers 2 --seed 193 --quiet $CAM \
    --clearance-weight 3 --contact-prob 1 --contact-gap 0.05 --recovery-prob 0 --max-length 8 --max-frames 10
fi
[ -f ${C}_first/dataset.json ] || python models/pignav-sim-apt0/eval/first_frames_view.py $C ${C}_first
OUT=runs/r2v6
r2v6_mix
LOG=$HERE/r2v6_log.jsonl cam_finetune $OUT $M 193 1500 "${R2V6_DATA[@]}" --negative-prob 0.2 --negative-min-distance 3 \
  --negative-max-distance 8
alone_vs_v6 $OUT/last $M/eval/r2v6
echo "round 2 from version 6 done"
