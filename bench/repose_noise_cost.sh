#!/usr/bin/env bash
# The repose noise/cost table of docs/repose.md: seed-to-seed scatter of every read-out operator
# against CPU seconds, per grain size, in the lab's 20 mm x 30 mm tube and in a tube scaled with
# the grain (D = 20 d, H = 30 d, plate radius 50 d), at a cohesionless and a cohesive point; plus
# the surface-energy scaling check (gamma ~ d against gamma ~ d^2, docs/coarse_graining.md).
#
# usage: bench/repose_noise_cost.sh run [CELL ...]    simulate the cells (default: all); a seed whose
#                                                     result.json exists is not run again
#        bench/repose_noise_cost.sh table             re-read every stored heap with REGOCAL's
#                                                     operators and print the table (Markdown)
#        bench/repose_noise_cost.sh list              the cells
# Environment: REGOCAL (default build/service/regocal), OUT (default /tmp/repose_noise_cost),
#              JOBS (runs at a time, default 2, one thread each), SEEDS (default 1..8).
# Every run is `regocal simulate` with --set overrides on configs/experiments/repose_quick.json;
# its CPU time is /usr/bin/time's user + system seconds, written beside its result.json.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
REGOCAL="${REGOCAL:-$ROOT/build/service/regocal}"
OUT="${OUT:-/tmp/repose_noise_cost}"
JOBS="${JOBS:-2}"
SEEDS="${SEEDS:-1 2 3 4 5 6 7 8}"
CFG="$ROOT/configs/experiments/repose_quick.json"
PP="pairs.lhs1-lhs1"

# cell NAME DIAMETER_M TUBE(lab|scaled) GAMMA_J_M2 [SPREAD [KEY=VALUE,...]]: prints the --set
# arguments of one run. SPREAD > 0: radii uniform in (1 +- SPREAD) x d/2 instead of monodisperse;
# KEY=VALUE pairs (comma-separated) are further overrides, e.g. the sliding friction.
cell_args() {
  python3 - "$@" <<'EOF'
import json, sys
name, d, tube, gamma = sys.argv[1], float(sys.argv[2]), sys.argv[3], float(sys.argv[4])
spread = float(sys.argv[5]) if len(sys.argv) > 5 else 0.0
extra = [kv for kv in sys.argv[6].split(",") if kv] if len(sys.argv) > 6 and sys.argv[6] != "-" else []
r = d / 2
ke = 1e-9 * (r / 1e-3) ** 3           # the fidelities' rule: the same rms speed means settled
size = ({"kind": "monodisperse", "radius_m": r} if spread == 0 else
        {"kind": "uniform", "min_radius_m": r * (1 - spread), "max_radius_m": r * (1 + spread)})
sets = [f'particles.size_distribution={json.dumps(size)}',
        f"fill.kinetic_energy_per_particle_J={ke:.6g}", f"rest.kinetic_energy_per_particle_J={ke:.6g}",
        f"pairs.lhs1-lhs1.surface_energy_J_m2={gamma:.6g}"]
if tube == "scaled":
    sets += [f"cylinder.inner_diameter_m={20 * d:.6g}", f"cylinder.height_m={30 * d:.6g}",
             f"plate.radius_m={50 * d:.6g}"]
sets += extra
print("\n".join(sets))
EOF
}

# The cells: NAME DIAMETER_M TUBE GAMMA_J_M2. Cohesive points: 0.02 J/m^2 at d = 2 mm, scaled to
# other sizes by gamma ~ d ("_gd") and by gamma ~ d^2 ("_gd2", the Bond-number rule).
CELLS=$(cat <<'EOF'
lab_d3.0_dry     0.0030 lab    1e-7
lab_d2.0_dry     0.0020 lab    1e-7
lab_d1.6_dry     0.0016 lab    1e-7
lab_d1.3_dry     0.0013 lab    1e-7
lab_d1.0_dry     0.0010 lab    1e-7
scaled_d3.0_dry  0.0030 scaled 1e-7
scaled_d2.0_dry  0.0020 scaled 1e-7
lab_d2.0_coh     0.0020 lab    0.02
lab_d3.0_coh_gd  0.0030 lab    0.03
lab_d3.0_coh_gd2 0.0030 lab    0.045
lab_d1.3_coh_gd  0.0013 lab    0.013
lab_d1.3_coh_gd2 0.0013 lab    0.00845
lab_d1.6_coh_gd  0.0016 lab    0.016
lab_d1.0_coh_gd  0.0010 lab    0.01
lab_d1.6_coh_gd2 0.0016 lab    0.0128
lab_d1.0_coh_gd2 0.0010 lab    0.005
scaled_d2.0_coh  0.0020 scaled 0.02
lab_d2.0_dry_p10 0.0020 lab    1e-7 0.1
lab_d2.0_dry_p25 0.0020 lab    1e-7 0.25
lab_d1.6_mu0.3   0.0016 lab    1e-7 0 pairs.lhs1-lhs1.sliding_friction=0.3
lab_d1.0_mu0.3   0.0010 lab    1e-7 0 pairs.lhs1-lhs1.sliding_friction=0.3
EOF
)

run_one() {  # run_one NAME D TUBE GAMMA SPREAD EXTRA SEED
  local dir="$OUT/$1/seed$7"
  [[ -f "$dir/result.json" ]] && return 0
  mkdir -p "$dir"
  mapfile -t sets < <(cell_args "$1" "$2" "$3" "$4" "$5" "$6")
  local args=()
  for s in "${sets[@]}"; do args+=(--set "$s"); done
  /usr/bin/time -f "%U %S %e" -o "$dir/time.txt" "$REGOCAL" simulate "$CFG" "${args[@]}" --set "seed=$7" \
    --threads 1 --out "$dir.tmp" > /dev/null 2> "$dir/stderr.txt" || { echo "$1 seed $7 failed" >&2; return 0; }
  mv "$dir.tmp/result.json" "$dir/result.json"
  rm -rf "$dir.tmp"
  echo "$1 seed $7: $(cut -d' ' -f1 "$dir/time.txt") s CPU" >&2
}
export -f run_one cell_args
export OUT REGOCAL CFG

case "${1:-}" in
  list) echo "$CELLS" ;;
  run)
    shift
    want=" $* "
    while read -r name d tube gamma spread extra; do
      [[ $# -eq 0 || "$want" == *" $name "* ]] || continue
      for s in $SEEDS; do echo "$name $d $tube $gamma ${spread:-0} ${extra:--} $s"; done
    done <<< "$CELLS" | xargs -P "$JOBS" -L 1 bash -c 'run_one "$@"' _
    ;;
  table)
    python3 "$ROOT/bench/repose_noise_cost_table.py" "$REGOCAL" "$OUT"
    ;;
  *) sed -n 2,16p "$0"; exit 2 ;;
esac
