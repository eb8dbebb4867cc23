#!/usr/bin/env bash
# The commands behind docs/benchmarks.md. Each writes one JSON result next to this script;
# `pignav bench --table docs/benchmarks/*.json` prints the table. Short runs with pauses in between:
# the machine these ran on was shared (see the load column).
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${OUT:-docs/benchmarks}  # OUT=DIR writes the JSONs elsewhere
T=${THREADS:-1}
BUNDLED=(--size tiny --depth 4 --patch-size 8 --image-size 64)  # the bundled pignav-sim shape
run() { uptime; pignav bench "$@"; sleep "${PAUSE:-15}"; }

run --size base --dtype float32  --threads "$T" --seconds 20 --onnx --json $out/base-float32-t$T.json
run --size base --dtype bfloat16 --threads "$T" --seconds 20 --json $out/base-bfloat16-t$T.json
run --size base --dtype int8     --threads "$T" --seconds 20 --json $out/base-int8-t$T.json
run "${BUNDLED[@]}" --dtype float32  --threads "$T" --batch 64 --onnx --json $out/bundled-float32-t$T.json
run "${BUNDLED[@]}" --dtype bfloat16 --threads "$T" --batch 64 --json $out/bundled-bfloat16-t$T.json
run "${BUNDLED[@]}" --dtype int8     --threads "$T" --batch 64 --json $out/bundled-int8-t$T.json

# where the time goes (torch.profiler over 5 steps; the table's figures do not come from these runs)
run --size base --dtype bfloat16 --threads "$T" --seconds 5 --no-reference --profile --json $out/profile-base-bfloat16-t$T.json
run --size base --dtype int8 --threads "$T" --seconds 5 --no-reference --profile --json $out/profile-base-int8-t$T.json
run "${BUNDLED[@]}" --dtype bfloat16 --threads "$T" --seconds 3 --no-reference --profile --json $out/profile-bundled-bfloat16-t$T.json
