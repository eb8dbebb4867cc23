#!/usr/bin/env bash
# Session 20's measurements on a CPU without AMX or AVX512-BF16 (docs/benchmarks.md, "CPUs without AMX"). Run on an
# idle machine (2 cores; a background job ruins the timings). About 15 minutes there.
#   bash docs/benchmarks/s20/run.sh            # writes the JSONs next to this script
# FRAMES: simulator frames for the bundled checkpoint's deviation (as docs/benchmarks/s9/run.sh makes them).
set -euo pipefail
OUT=${OUT:-docs/benchmarks/s20}
FRAMES=${FRAMES:-/tmp/pignav-frames-s0-seed9}
mkdir -p "$OUT"
[ -d "$FRAMES" ] || pignav-demo datagen --scene 0 --trajectories 48 --seed 9 --no-npy --quiet --out "$FRAMES"
grep -o -w -E "amx_bf16|amx_int8|avx512_bf16|avx512_vnni|avx512f" /proc/cpuinfo | sort | uniq -c > "$OUT/cpu_flags.txt"
python -c "import time, torch; a = torch.randint(-128, 128, (512, 512), dtype=torch.int8); torch._int_mm(a, a); \
t = time.perf_counter(); torch._int_mm(a, a); print(f'torch._int_mm 512 x 512: {2 * 512**3 / 1e9 / (time.perf_counter() - t):.2f} GOP/s')" \
  | tee "$OUT/int_mm.txt"  # the int8 peak before session 20
python -c "import torch, warnings; warnings.simplefilter('ignore'); from pignav_sdk.precision import Int8Linear; \
torch.manual_seed(0); p = torch.nn.Linear(64, 48); x = torch.randn(1, 5, 64); \
print(f'Int8Linear vs float32 on a 64-wide layer: max abs error {float((Int8Linear(p)(x) - p(x)).abs().max()):.3f}')" \
  | tee "$OUT/int8_linear_probe.txt"  # oneDNN's u8s8 kernel without VNNI (the int8 copy's check allows 0.05)
for dtype in float32 bfloat16 int8; do
  pignav bench --size pignav-sim-apt0 --dtype $dtype --threads 2 --seconds 10 --frames "$FRAMES" --pairs 48 \
    --json "$OUT/bundled-$dtype-t2.json"
done
for dtype in float32 int8 bfloat16; do  # ViT-B/16 at 224 px, random weights
  pignav bench --size base --dtype $dtype --threads 2 --seconds 20 --pairs 8 --json "$OUT/base-$dtype-t2.json"
done
python docs/benchmarks/s20/train_speed.py --steps 30 --profile --json "$OUT/train_speed.json" \
  | tee "$OUT/train_speed.txt"  # pignav train's step, fp32 / bf16; a profile of the float32 step
pignav bench --table "$OUT"/bundled-*-t2.json "$OUT"/base-*-t2.json
