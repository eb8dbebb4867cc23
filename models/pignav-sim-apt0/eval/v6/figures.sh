#!/usr/bin/env bash
# The model card's two episode pictures of version 6 (docs/img/eval_apt0_v6_*.png): hard episode 2 (8-16 m, solved
# alone) and easy episode 7 (failed: pinned), from the first episodes of the benchmark's seed-0 sets (the same
# episodes as eval_apt0_s0.json; the script checks that they end as they did there). About 3 min on 2 cores.
#   bash models/pignav-sim-apt0/eval/v6/figures.sh
set -euo pipefail
T=$(mktemp -d)
pignav-demo eval --model pignav-sim-apt0 --scene 0 --level hard --episodes 3 --quiet --plots "$T" --json "$T/hard.json"
pignav-demo eval --model pignav-sim-apt0 --scene 0 --level easy --episodes 8 --quiet --plots "$T" --json "$T/easy.json"
python - "$T" <<'PY'
import json, sys
ref = {(e["level"], e["index"]): e for e in json.load(open("models/pignav-sim-apt0/eval/v6/eval_apt0_s0.json"))["episodes"]}
for name in ("hard", "easy"):
    for e in json.load(open(f"{sys.argv[1]}/{name}.json"))["episodes"]:
        r = ref[(e["level"], e["index"])]
        assert (e["success"], e["steps"], e["collisions"]) == (r["success"], r["steps"], r["collisions"]), (e, r)
print("the episodes end as in eval_apt0_s0.json")
PY
cp "$T/hard_002.png" docs/img/eval_apt0_v6_hard_002.png
cp "$T/easy_007.png" docs/img/eval_apt0_v6_easy_007.png
rm -rf "$T"
echo "wrote docs/img/eval_apt0_v6_hard_002.png docs/img/eval_apt0_v6_easy_007.png"
