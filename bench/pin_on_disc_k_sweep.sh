#!/usr/bin/env bash
# Issue point 5: depth is proportional to the wear coefficient over four decades.
# Runs the pin_on_disc config (default: the quick one) with acceleration 1 and
# k = 1e-13 .. 1e-9 m^3/J, then fits d = c k through the origin and prints c and R^2.
# Usage: bench/pin_on_disc_k_sweep.sh [CONFIG] [REGOCAL_BINARY] [THREADS]
set -euo pipefail
config=${1:-configs/experiments/pin_on_disc_quick.json}
regocal=${2:-build/service/regocal}
threads=${3:-1}
out=$(mktemp -d)
for k in 1e-13 1e-12 1e-11 1e-10 1e-9; do
  "$regocal" simulate "$config" --set wear.volume_per_shear_work_m3_J=$k --set wear.acceleration_factor=1 \
    --threads "$threads" --out "$out/k_$k" > "$out/k_$k.log" 2>&1
done
python3 - "$out" <<'PY'
import json, sys, glob, os
rows = []
for d in sorted(glob.glob(os.path.join(sys.argv[1], "k_*"))):
    if not os.path.isdir(d):
        continue
    r = json.load(open(os.path.join(d, "result.json")))
    rows.append((float(os.path.basename(d)[2:]), r["wear_depth_mean_m"], r["shear_work_J"], r["wall_s"]))
rows.sort()
skd = sum(k * d for k, d, _, _ in rows); skk = sum(k * k for k, _, _, _ in rows)
c = skd / skk
mean = sum(d for _, d, _, _ in rows) / len(rows)
r2 = 1 - sum((d - c * k) ** 2 for k, d, _, _ in rows) / sum((d - mean) ** 2 for _, d, _, _ in rows)
for k, d, w, t in rows:
    print(f"k = {k:.0e} m^3/J  depth = {d:.4e} m  depth/k = {d / k:.5e} J/m^2  shear work = {w:.5e} J  wall = {t:.1f} s")
print(f"slope c = {c:.5e} J/m^2 (= {c * 1e-6:.5e} J/mm^2)   R^2 = {r2:.6f}")
PY
