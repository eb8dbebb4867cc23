#!/usr/bin/env bash
# Episode by episode, a candidate's bundle checks against the bundled version's (`diagnose --compare`: successes
# gained and lost, sign test) for every closed-loop run both folders hold; writes NEW/compare_TAG_NAME.json.
# Usage: bash models/pignav-sim-apt0/eval/compare_versions.sh OLD_DIR NEW_DIR TAG
#   e.g. bash models/pignav-sim-apt0/eval/compare_versions.sh models/pignav-sim-apt0/eval/v5 \
#          models/pignav-sim-apt0/eval/v6 v5          (version 4's checks are the files directly in eval/)
set -euo pipefail
OLD=${1:?usage: compare_versions.sh OLD_DIR NEW_DIR TAG}
NEW=${2:?usage: compare_versions.sh OLD_DIR NEW_DIR TAG}
TAG=${3:?usage: compare_versions.sh OLD_DIR NEW_DIR TAG}
for name in eval_apt0_s0 guard_easy_s0 guard_medium_s0 guard_hard_s0 topomap_medium_s0 topomap_hard_s0 \
    topomap_hard_s1; do
  if [ -f "$OLD/$name.json" ] && [ -f "$NEW/$name.json" ]; then
    python -m pignav_demo.diagnose --compare "$OLD/$name.json" "$NEW/$name.json" --json "$NEW/compare_${TAG}_$name.json" \
      > /dev/null
    echo "wrote $NEW/compare_${TAG}_$name.json"
  fi
done
