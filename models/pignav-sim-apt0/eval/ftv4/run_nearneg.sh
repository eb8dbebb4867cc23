#!/usr/bin/env bash
# Session 43: does a near lower bound (look-alike negatives from 1 m instead of 3 m) fix ftv4op5b3's placement?
# ftv4op5b3 + 750 steps of run_distfocus.sh's mix and loss, negatives from 1 m, backward 0.35, seed 431: the train
# options parse to the same values as the session's run (a first form of this script spelt the command out), whose
# map scores at hard are checks_ftv4op5b3n1/map_scores_hard_s0.json. run_distfocus.sh's other checks (near-goal,
# calibration, alone, routes, the raw map) were not run for it; this runs them (finished JSONs are kept).
# Run from the repository root:   bash models/pignav-sim-apt0/eval/ftv4/run_nearneg.sh
set -euo pipefail
MODEL=runs/ftv4op5b3/last TAG=ftv4op5b3n1 STEPS=750 LR=1e-4 DW=0.2 \
  TRAIN="--negative-min-distance 1 --backward-prob 0.35 --seed 431" \
  bash models/pignav-sim-apt0/eval/ftv4/run_distfocus.sh
