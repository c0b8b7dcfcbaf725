#!/usr/bin/env bash
# The engine's own signatures of the diagnosis's engine-level effects (issue #15, item 3): how the
# repose heap's read-outs (h/r, bottom slope, apex, the poured column's packing) move with sliding
# friction, rolling resistance, surface energy and the size distribution's width, measured with
# the DEM at the quick fidelity (d 1.6 mm, the lab's 20 mm tube), S seeds per cell (common seeds).
# `fit` turns the cell means into the coefficients of the reduced lab model's "engine" set
# (optimizer/diagnosis/reduced_lab.cpp, docs/diagnosis.md "The reduced model refitted to the
# engine") and writes them with the cell table to bench/data/reduced_lab_signatures.json.
#
# usage: bench/reduced_lab_signatures.sh run     simulate every cell (a seed whose result.json
#                                                exists is not run again)
#        bench/reduced_lab_signatures.sh fit     print the cell table and the fitted coefficients,
#                                                write bench/data/reduced_lab_signatures.json
# Environment: REGOCAL (default build/service/regocal), OUT (default /tmp/reduced_lab_signatures),
#              JOBS (runs at a time, default 2, one thread each), SEEDS (default 1..6).
# The base point is the twin's base model (docs/diagnosis.md "Twin design"): sliding friction 0.45,
# gamma 1e-7 J/m^2 x (1.6 mm / 75 um)^2, the quick fidelity's monodisperse 0.8 mm grains, but with
# rolling friction 0.3 on the grain-grain and grain-plate contacts: spheres without rolling
# resistance do not form a heap (measured here: a flat heap, 1,316 of 2,813 grains off the 50 mm
# plate), so the engine's base carries it and the rolling-resistance effect's mu_r is the excess
# over it on the grain-grain contacts (cells at 0.3 + mu_r). Surface energy is set at the quick scale by the
# Bond-number rule the shipped jobs use (gamma ~ d^2, docs/coarse_graining.md): lab gamma x 455.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
REGOCAL="${REGOCAL:-$ROOT/build/service/regocal}"
OUT="${OUT:-/tmp/reduced_lab_signatures}"
JOBS="${JOBS:-2}"
SEEDS="${SEEDS:-1 2 3 4 5 6}"
CFG="$ROOT/configs/experiments/repose_quick.json"
BASE_ROLLING=0.3
SCALE=455.1  # (1.6e-3 / 75e-6)^2: lab surface energy -> quick-scale surface energy (Bond rule)

# NAME MU_S MU_R GAMMA_LAB_J_M2 WIDTH: the cells (one change from the base each); MU_R is the
# excess rolling friction over the base's 0.3.
cells() {
  cat <<'EOF'
base 0.45 0 1e-7 0
friction_0.25 0.25 0 1e-7 0
friction_0.70 0.70 0 1e-7 0
rolling_0.10 0.45 0.10 1e-7 0
rolling_0.25 0.45 0.25 1e-7 0
rolling_0.50 0.45 0.50 1e-7 0
cohesion_1e-5 0.45 0 1e-5 0
cohesion_3e-5 0.45 0 3e-5 0
cohesion_1e-4 0.45 0 1e-4 0
width_0.3 0.45 0 1e-7 0.3
width_0.6 0.45 0 1e-7 0.6
EOF
}

run_one() {  # NAME MU_S MU_R GAMMA WIDTH SEED
  local name=$1 mu=$2 mur=$3 gamma=$4 w=$5 seed=$6
  local dir="$OUT/$name/seed$seed"
  [ -f "$dir/result.json" ] && return 0
  mkdir -p "$dir"
  local g size
  g=$(python3 -c "print('%.6g' % ($gamma * $SCALE))")
  size=$(python3 -c "import json; r=8e-4; w=$w; print(json.dumps({'kind':'monodisperse','radius_m':r} if w == 0 else {'kind':'uniform','min_radius_m':r*(1-w),'max_radius_m':r*(1+w)}))")
  /usr/bin/time -f "%U %S" -o "$dir/cpu_s" "$REGOCAL" simulate "$CFG" --threads 1 --out "$dir" \
    --set seed="$seed" --set "particles.size_distribution=$size" \
    --set fill.kinetic_energy_per_particle_J=5.12e-10 --set rest.kinetic_energy_per_particle_J=5.12e-10 \
    --set pairs.lhs1-lhs1.sliding_friction="$mu" \
    --set pairs.lhs1-lhs1.rolling_friction="$(python3 -c "print($BASE_ROLLING + $mur)")" \
    --set pairs.lhs1-steel_plate.rolling_friction="$BASE_ROLLING" \
    --set pairs.lhs1-lhs1.surface_energy_J_m2="$g" > "$dir/log" 2>&1 || echo "failed: $name seed $seed (see $dir/log)"
}
export -f run_one
export OUT REGOCAL CFG SCALE BASE_ROLLING

case "${1:-}" in
  run)
    mkdir -p "$OUT"
    cells | while read -r name mu mur gamma w; do
      for s in $SEEDS; do echo "$name $mu $mur $gamma $w $s"; done
    done | xargs -P "$JOBS" -L 1 bash -c 'run_one "$@"' _
    ;;
  fit)
    cells > "$OUT/cells.txt"
    python3 "$ROOT/bench/reduced_lab_signatures_fit.py" "$OUT" "$ROOT/bench/data/reduced_lab_signatures.json"
    ;;
  *)
    sed -n '2,20p' "$0"
    exit 2
    ;;
esac
