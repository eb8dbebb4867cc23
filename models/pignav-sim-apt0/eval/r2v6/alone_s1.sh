#!/usr/bin/env bash
# Session 24: is round 2's drop alone (0.62 / 0.38 / 0.06 against version 6's 0.68 / 0.40 / 0.14 on the seed-0
# episodes, p 0.2) real? Both models alone on 50 other episodes of each level (episode seed 1), compared episode by
# episode (version 6 is eval/camera/camct_rear_s21, the same weights as its bundled file). About 20 min on 2 cores.
#   bash models/pignav-sim-apt0/eval/r2v6/alone_s1.sh
set -euo pipefail
D=models/pignav-sim-apt0/eval/r2v6
[ -f $D/eval_v6_s1.json ] || pignav-demo eval --model models/pignav-sim-apt0/eval/camera/camct_rear_s21 --scene 0 \
  --level all --episodes 50 --seed 1 --quiet --json $D/eval_v6_s1.json
[ -f $D/eval_apt0_s1.json ] || pignav-demo eval --model models/pignav-sim-apt0/eval/camera/r2v6_s24 --scene 0 \
  --level all --episodes 50 --seed 1 --quiet --json $D/eval_apt0_s1.json
python -m pignav_demo.diagnose --compare $D/eval_v6_s1.json $D/eval_apt0_s1.json --json $D/compare_v6_eval_apt0_s1.json
