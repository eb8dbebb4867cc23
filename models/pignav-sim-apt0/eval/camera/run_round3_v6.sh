#!/usr/bin/env bash
# Session 25's next lever, written for session 26: coverage at scale. Shown the exact pins of 4 failed episodes the
# model learns their way out, and not that of the other pins (eval/modes/run_pin_fit.sh); round 2 showed it only 476
# hand-over drives at version 6's blocked moves (run_round2_v6.sh: 300 rollouts). This round: 3,000 rollouts of
# version 6 through its rear camera on random tasks, each handed over to the clearance-keeping expert at its first 4
# blocked moves, in 6 chunks of 500 (own seeds, so a kill loses one chunk at most and a rerun resumes), then 3000 steps
# from version 6 on them (x2, their first frames x2) beside round 2's folders (made here when missing), with
# the look-alike negatives; then the policy alone on the benchmark's first 50 episodes of each level, compared
# episode by episode with version 6.
# Usage: bash models/pignav-sim-apt0/eval/camera/run_round3_v6.sh   (resumable; estimated on the 2-core AMD EPYC
# from round 2's rates: round 2's data 22 min when missing, rollouts about 55 min, training about 45, evaluation 7)
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/camera
source $HERE/finetune.sh
M=models/pignav-sim-apt0
need_v6 run_round3_v6.sh
r2v6_data
R=data/r3v6
D=(--data data/cam_rear --data data/contact_rear3 --data data/contact_rear3_first --data data/r2v6_collide
   --data data/r2v6_onpolicy --data data/r2v6_neargoal_d)
for i in 0 1 2 3 4 5; do
  cam_onpolicy $M ${R}_collide$i --rollouts 500 --handovers 4 --handover-at collision --resume-after 3 --seed $((311 + i))
  python models/pignav-sim-apt0/eval/first_frames_view.py ${R}_collide$i ${R}_collide${i}_first
  D+=(--data ${R}_collide$i --data ${R}_collide$i --data ${R}_collide${i}_first --data ${R}_collide${i}_first)
done
OUT=runs/r3v6
LOG=$HERE/r3v6_log.jsonl cam_finetune $OUT $M 195 3000 "${D[@]}" --negative-prob 0.2 --negative-min-distance 3 \
  --negative-max-distance 8
alone_vs_v6 $OUT/last $M/eval/r3v6
echo "round 3 from version 6 done"
