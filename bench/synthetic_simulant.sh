#!/usr/bin/env bash
# The synthetic-simulant walk-through of docs/new_simulant.md, reproduced: five heaps made by the
# engine at known parameters (surface energy 0.02 J/m^2, friction 0.5, seeds 101-105, a 14 mm x
# 21 mm cylinder lifted at 0.05 m/s, the quick fidelity's 1.6 mm grains) are read by h/r and by the
# top slope and written into a simulant sheet; then `regocal calibrate --simulant` (h/r only,
# budget 8) and `regocal diagnose --simulant` (both readings; the base model has no cohesion: the
# withheld effect) run on it. ~8 min wall on 2 cores. Prints the recovered surface energy and the
# diagnosis verdict.  Usage: bench/synthetic_simulant.sh BUILD_DIR [OUT_DIR]
set -euo pipefail
BUILD=${1:?usage: bench/synthetic_simulant.sh BUILD_DIR [OUT_DIR]}
OUT=${2:-synthetic-simulant}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
REGOCAL="$BUILD/service/regocal"
mkdir -p "$OUT"
# The heap the calibration job runs (repose_quick + the quick fidelity + the sheet's conditions).
sets=(--set fidelity=quick --set particles.size_distribution='{"kind":"monodisperse","radius_m":0.0008}'
      --set fill.kinetic_energy_per_particle_J=5.12e-10 --set rest.kinetic_energy_per_particle_J=5.12e-10
      --set cylinder.inner_diameter_m=0.014 --set cylinder.height_m=0.021 --set lift.speed_m_s=0.05
      --set materials.lhs1.density_kg_m3=2166.67 --set pairs.lhs1-lhs1.sliding_friction=0.5
      --set pairs.lhs1-lhs1.surface_energy_J_m2=0.02)
hr=() top=()
for seed in 101 102 103 104 105; do
  "$REGOCAL" simulate "$ROOT/configs/experiments/repose_quick.json" "${sets[@]}" --set seed=$seed --threads 1 --out "$OUT/lab_$seed" > /dev/null
  hr+=("$(jq .angles_deg.h_over_r "$OUT/lab_$seed/result.json")")
  top+=("$(jq .angles_deg.top "$OUT/lab_$seed/result.json")")
done
list() { local IFS=,; echo "[$*]"; }
sheet() {  # sheet FILE WITH_TOP
  jq -n --argjson hr "$(list "${hr[@]}")" --argjson top "$(list "${top[@]}")" --argjson with_top "$2" '{
    sheet_format: "regocal-simulant-sheet/1", name: "SYNTH-1",
    description: "synthetic simulant: its measurements made by the engine at known parameters",
    dem_true_density_kg_m3: 2166.67,
    tests: {repose_cylinder_lift: {conditions: {cylinder_inner_diameter_m: 0.014, cylinder_height_m: 0.021, lift_speed_m_s: 0.05}, source: "synthetic"}},
    measurements: ([{name: "repose h/r", test: "repose_cylinder_lift", operator: "h_over_r", unit: "deg", replicates: $hr,
                     source: "the engine at surface energy 0.02 J/m^2, friction 0.5, seeds 101-105"}]
                   + (if $with_top then [{name: "repose top slope", test: "repose_cylinder_lift", operator: "top_slope", unit: "deg",
                                          replicates: $top, source: "the same heaps"}] else [] end))}' > "$1"
}
sheet "$OUT/synth.json" false
sheet "$OUT/synth_top.json" true
echo "lab heaps: h/r $(list "${hr[@]}"), top $(list "${top[@]}")"
"$REGOCAL" calibrate --simulant "$OUT/synth.json" --fidelity quick --budget 8 --db "$OUT/runs.db" --out "$OUT/cal" 2> "$OUT/cal.log" | grep -E "surface_energy|held"
"$REGOCAL" diagnose --simulant "$OUT/synth_top.json" --db "$OUT/runs.db" --out "$OUT/gap" 2> "$OUT/gap.log" | grep -E "diagnosis|ACCEPTED|BIC"
echo "report: $OUT/gap/report.md"
