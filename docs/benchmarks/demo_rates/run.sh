#!/usr/bin/env bash
# The web demo's measured rates (docs/demo.md, "Measured rates"): one JSON per driver in this folder.
# Run from the repository root on an otherwise idle machine; about 1 min per driver (30 s of driving, browser start).
set -euo pipefail
D=docs/benchmarks/demo_rates
M="python -m pignav_demo.measure_serve --seconds 30"
$M --random-init tiny --depth 4 --image-size 64 --patch-size 8 --json $D/tiny.json
$M --model oracle --json $D/oracle.json
$M --model pignav-sim-apt0 --json $D/pignav-sim-apt0.json
$M --random-init small --json $D/small.json
$M --random-init base --json $D/base.json
