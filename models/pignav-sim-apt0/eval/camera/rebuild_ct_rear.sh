#!/usr/bin/env bash
# Session 21: session 19's best policy-alone model (runs/camct_rear: the rear-mounted 120 deg camera, version 5 +
# three fine-tunes) rebuilt from scratch on a machine without AMX (float32 training; data/ and runs/ of session 19
# were gone), and evaluated again, episode by episode against session 19's run (docs/training.md, "Session 21").
# Its weights are committed beside this script (camct_rear_s21/), so the next change of machine loses nothing.
# Usage: bash models/pignav-sim-apt0/eval/camera/rebuild_ct_rear.sh   (resumable; on 2 cores without AMX: run.sh
# rear 1 h, the on-policy rollouts 47 min, two fine-tunes of 37 min, the contact data 40 min, evaluation 10 min)
set -euo pipefail
HERE=models/pignav-sim-apt0/eval/camera
bash $HERE/run_contact.sh rear   # its own evaluations are skipped: session 19's JSONs are committed
for lv in easy medium; do
  [ -f $HERE/eval_ct_rear_${lv}_s21.json ] || pignav-demo eval --model runs/camct_rear/last --level $lv --episodes 50 \
    --quiet --json $HERE/eval_ct_rear_${lv}_s21.json
  python -m pignav_demo.diagnose --compare $HERE/eval_ct_rear_${lv}_s0.json $HERE/eval_ct_rear_${lv}_s21.json \
    --json $HERE/compare_ct_rear_s19_s21_${lv}.json
done
echo "rebuild of camct_rear done"
