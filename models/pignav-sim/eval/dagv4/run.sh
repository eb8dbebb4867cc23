#!/usr/bin/env bash
# Session 35: a DAgger round from version 4, the states it pins itself in weighted. At its own pins version 4 still
# drives straight on (eval/contact/pinned_ct2_s1000.json: 3 deg off straight ahead at the median pinned step, the
# expert's move 133 deg from the wall), though it fits held-out contact starts better than version 3: the states it
# is blocked in are not quite datagen's contact starts. Here version 4 (MODEL, default models/pignav-sim) drives in
# scenes 1-199 and the clearance-keeping expert takes over at its first 4 blocked moves from step 3 on (10 rollouts
# a scene, each expert drive at most 16 frames: as eval/dagger/run.sh's round 1 did for version 2); then 1500 steps
# from version 4 (lr 1e-4, seed 531, version 2's loss and options) on version 2's data, the contact starts (twice,
# their first frames x24, as version 4) and these hand-overs (three times, their first frames OWN times, default
# 24). Round 1's rollouts of version 2 (data/zs_dag1_*, in versions 3 and 4's mix) are left out: this session's
# machine had lost them and their 52.8 min did not fit. Makes any missing dataset first (the card's commands, about
# 45 min on 2 cores), then the checks (yaw, steering, closed loop in scenes 1000-1002, pinned steps) into
# eval/dagv4/ as *_TAG (default dv4). Run from the repository root (resumable: finished datasets and runs are kept,
# a dataset cut off half way is finished with --resume, training goes on from its last checkpoint).
#   bash models/pignav-sim/eval/dagv4/run.sh
set -euo pipefail
HERE=models/pignav-sim/eval/dagv4
MODEL=${MODEL:-models/pignav-sim}
TAG=${TAG:-dv4}
OWN=${OWN:-24}
CAM="--camera-hfov 120 --camera-forward -0.35"; CL="--clearance-weight 3 --preferred-clearance 0.3"
SCENES=$(for s in $(seq 1 199); do printf -- "--scene %d " "$s"; done)
t() { echo "$(date -u +%H:%M:%S) $*"; }
G="pignav-demo datagen $SCENES --workers 2 --quiet --resume $CAM $CL"   # --resume: a killed run goes on
[ -f data/zs_inview/dataset.json ] || { t zs_inview; $G --trajectories 25 --out data/zs_inview \
  --max-length 4 --max-frames 16 --recovery-prob 1.0 --recovery-angle 5 55 --seed 401; }
[ -f data/zs_expert/dataset.json ] || { t zs_expert; $G --trajectories 4 --out data/zs_expert \
  --max-length 12 --max-frames 48 --seed 402; }
[ -f data/rot20/dataset.json ] || { t rot20; python models/pignav-sim/eval/matching/make_rotations.py --scenes 1-20 \
  --spots 100 --out data/rot20; }
[ -f data/rot_unseen/dataset.json ] || { t rot_unseen; python models/pignav-sim/eval/matching/make_rotations.py \
  --scenes 1000-1002 --spots 50 --seed 302 --out data/rot_unseen; }
python models/pignav-sim-apt0/eval/first_frames_view.py data/rot20 data/rot20_far --sample-frames 3 --goal-end
C=data/zs_contact
[ -f $C/dataset.json ] || { t zs_contact; $G --trajectories 25 --out $C --seed 541 \
  --contact-prob 1 --contact-gap 0.05 --recovery-prob 0 --max-length 8 --max-frames 10; }
python models/pignav-sim-apt0/eval/first_frames_view.py $C ${C}_first
D=data/zs_${TAG}_collide
[ -f $D/dataset.json ] || { t "$D (rollouts of $MODEL)"; pignav-demo onpolicy --model $MODEL $SCENES --max-frames 16 \
  --workers 2 --quiet --resume $CL --rollouts 10 --handovers 4 --handover-at collision --max-length 8 --out $D --seed 550; }
python models/pignav-sim-apt0/eval/first_frames_view.py $D ${D}_first
t train
rep() { for _ in $(seq "$2"); do printf -- "--data %s " "$1"; done; }
EXTRA="$(rep $C 2) $(rep ${C}_first 24) $(rep $D 3) $(rep ${D}_first $OWN)"
HERE=$HERE TAG=$TAG EXTRA="$EXTRA" R=0 PREV="" MODEL=$MODEL INIT=$MODEL bash models/pignav-sim/eval/dagger/run.sh
t checks
bash models/pignav-sim/eval/contact/checks.sh runs/zs_$TAG/last $TAG
t DONE
