#!/usr/bin/env bash
# Session 44: does training on nearby places of *other* drives fix ftv4op5b3's placement on the map? The map asks
# which of its nearby places the robot is at, across passes; plain samples show near pairs only along one drive.
# `pignav-demo pairs` writes each folder's pairs.json (frames of other trajectories within 3 m, with the path length
# the robot drives between them); ftv4op5b3 + STEPS of run_distfocus.sh's mix and loss with --cross-prob 0.5 (the
# folders with pairs: cam_rear and contact_rear_2500, about a quarter of the mix's samples), backward 0.35, seed 441.
# Map scores first (placement), then the policy alone; the map itself only if placement nears version 6's.
# Run from the repository root:   bash models/pignav-sim-apt0/eval/ftv4/run_cross.sh
# Second run (session 44): TAG=ftv4op5b3x2 CROSS=1.0 PAIRS="data/cam_rear data/contact_rear_2500
# data/op_ftv4op5n_onpolicy data/op_ftv4op5n_collide": every sample of those folders a cross pair (about a third of
# the mix's samples, the latest on-policy round's drives among them).
# Third run (session 44): the second without the look-alike negatives, TAG=ftv4op5b3x3 EXTRA="--negative-prob 0"
# CHECKS=map-scores (and the second's CROSS and PAIRS).
# PAIRS: the folders that give cross pairs; the mix's other folders that have a pairs.json get it moved aside
# (to pairs.json.off, restored when asked for again), so each run trains on the pairs it names.
set -euo pipefail
PAIRS=${PAIRS:-data/cam_rear data/contact_rear_2500}
for d in data/cam_rear data/contact_rear_2500 data/op_ftv4op5n_onpolicy data/op_ftv4op5n_collide; do
  if [[ " $PAIRS " == *" $d "* ]]; then
    [ -f $d/pairs.json ] || { [ -f $d/pairs.json.off ] && mv $d/pairs.json.off $d/pairs.json; } \
      || pignav-demo pairs $d --quiet
  elif [ -f $d/pairs.json ]; then mv $d/pairs.json $d/pairs.json.off; fi
done
MODEL=runs/ftv4op5b3/last TAG=${TAG:-ftv4op5b3x} STEPS=${STEPS:-1000} LR=1e-4 DW=0.2 \
  TRAIN="--cross-prob ${CROSS:-0.5} --backward-prob 0.35 --seed 441 ${EXTRA:-}" CHECKS=${CHECKS:-"map-scores eval"} \
  bash models/pignav-sim-apt0/eval/ftv4/run_distfocus.sh
