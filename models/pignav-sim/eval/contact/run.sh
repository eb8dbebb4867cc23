#!/usr/bin/env bash
# Session 34: contact starts for the zero-shot model. Version 3 still spends 90 % of its moves in unseen scenes
# blocked (eval/dagger/eval_dag1_s*.json): a robot pinned against a wall sees the same image again and repeats the
# move. pignav-sim-apt0 learned to back off what it sees from drives that start touching an obstacle (its card,
# version 5-6: datagen --contact-prob 1). Here the same across scenes 1-199 (25 drives a scene, through the zero-shot
# model's camera, the clearance-keeping expert), their first frames weighted x4 (first_frames_view.py), then 1500
# steps from version 3 on version 3's own mix (eval/dagger/run.sh, PREV=data/zs_dag1) plus the contact drives twice,
# and its checks, into eval/contact/ (*_ct1). ARM=control runs the same 1500 steps without the contact data
# (*_ct0): what the extra steps alone do. FIRST=N repeats the first frames N times instead of 4, as TAG (default
# ct1, with FIRST=4). Run from the repository root (resumable):
#   bash models/pignav-sim/eval/contact/run.sh              # contact arm (ct1)
#   ARM=control bash models/pignav-sim/eval/contact/run.sh  # control arm (ct0)
#   FIRST=24 TAG=ct2 bash models/pignav-sim/eval/contact/run.sh  # first frames x24: about a sixth of the samples (17 %)
# OWN=N also repeats N times the first frames of data/zs_dag1_collide's drives: the states version 2 itself was
# blocked at, where the expert took over (ct3: FIRST=24 OWN=24)
set -euo pipefail
HERE=models/pignav-sim/eval/contact
INIT=${INIT:-models/pignav-sim}   # version 3 when session 34 ran it (version 4 since: give INIT=runs/zs_dag1/last)
CAM="--camera-hfov 120 --camera-forward -0.35"; CL="--clearance-weight 3 --preferred-clearance 0.3"
SCENES=$(for s in $(seq 1 199); do printf -- "--scene %d " "$s"; done)
C=data/zs_contact
if [ "${ARM:-contact}" = control ]; then
  TAG=ct0 EXTRA=""
else
  [ -f $C/dataset.json ] || pignav-demo datagen $SCENES --trajectories 25 --out $C --workers 2 --quiet --seed 541 \
    $CAM $CL --contact-prob 1 --contact-gap 0.05 --recovery-prob 0 --max-length 8 --max-frames 10
  python models/pignav-sim-apt0/eval/first_frames_view.py $C ${C}_first
  FIRST=${FIRST:-4}
  TAG=${TAG:-ct1} EXTRA="--data $C --data $C $(for _ in $(seq $FIRST); do printf -- "--data ${C}_first "; done)"
  if [ "${OWN:-0}" != 0 ]; then
    python models/pignav-sim-apt0/eval/first_frames_view.py data/zs_dag1_collide data/zs_dag1_collide_first
    EXTRA="$EXTRA $(for _ in $(seq $OWN); do printf -- "--data data/zs_dag1_collide_first "; done)"
  fi
fi
HERE=$HERE TAG=$TAG EXTRA="$EXTRA" R=0 PREV=data/zs_dag1 MODEL=$INIT INIT=$INIT \
  bash models/pignav-sim/eval/dagger/run.sh
bash $HERE/checks.sh runs/zs_$TAG/last $TAG
