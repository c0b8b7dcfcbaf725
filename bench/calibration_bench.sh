#!/usr/bin/env bash
# Calibration benchmark (docs/calibration.md):
#   efficiency  DEM evaluations until each method's answer is one luck cannot give (every searched
#            parameter within 2 standard errors of the truth and determined, the DEM misfit within
#            the threshold; tests/optimizer/calibration_engine_test.cpp, "efficiency twin": a dry and
#            a cohesive heap of 3 mm grains, 3 common seeds per point, friction and surface energy
#            searched): surrogate loop vs NLopt BOBYQA on the DEM vs Latin-hypercube best-of-N, every
#            method's errors from the same surrogate posterior; seeds 1..SEEDS (default 5), each method
#            capped at MAX_EVALUATIONS (default 40: 20 points of 2 heaps); "> cap" when never.
#   quick    `regocal calibrate configs/jobs/lhs1_quick.json` end to end, then again (must report
#            0 simulated evaluations and the same result).
#   standard the full LHS-1 calibration at standard fidelity (configs/jobs/lhs1.json); hours.
#   multifidelity  CPU seconds of the two-fidelity loop (cheap 4 mm heaps) against expensive runs
#            alone (3 mm heaps) on the two-fidelity engine twin, seeds 1..SEEDS (default 3; ~15 min
#            of one core per seed); the table of docs/calibration.md (two-fidelity jobs).
# Usage: bench/calibration_bench.sh [efficiency] [quick] [standard] [multifidelity]
# Env: BUILD (default /work/build-calib), OUT (default /tmp/regocal-calibration-bench), THREADS (1;
#      2 runs the replicate seeds side by side), SEEDS, MAX_EVALUATIONS (efficiency: 5 seeds at 40 take
#      ~1 h of both cores).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${BUILD:-/work/build-calib}"
OUT="${OUT:-/tmp/regocal-calibration-bench}"
THREADS="${THREADS:-1}"
mkdir -p "$OUT"
cd "$ROOT"
what=("$@")
[ ${#what[@]} -eq 0 ] && what=(efficiency quick)

for w in "${what[@]}"; do
  echo "== $w: $(date -u +%FT%TZ), load: $(uptime | sed 's/.*load average: //')"
  case "$w" in
    efficiency)
      REGOCAL_TEST_THREADS="$THREADS" REGOCAL_BENCH_SEEDS="${SEEDS:-5}" REGOCAL_BENCH_MAX_EVALUATIONS="${MAX_EVALUATIONS:-40}" \
        REGOCAL_BENCH_OUT="$OUT/efficiency_bench.json" OMP_WAIT_POLICY=PASSIVE /usr/bin/time -v "$BUILD/tests/test_optimizer" "[calibration_bench]" \
        2> "$OUT/efficiency_bench.time" | tee "$OUT/efficiency_bench.log"
      grep -E "Elapsed|Maximum resident|User time" "$OUT/efficiency_bench.time" || true
      python3 "$ROOT/bench/calibration_efficiency_table.py" "$OUT/efficiency_bench.json"
      ;;
    multifidelity)
      REGOCAL_BENCH_SEEDS="${SEEDS:-3}" REGOCAL_BENCH_OUT="$OUT/multifidelity_bench.json" OMP_WAIT_POLICY=PASSIVE \
        "$BUILD/tests/test_optimizer" "[multifidelity_bench]" | tee "$OUT/multifidelity_bench.log"
      python3 - "$OUT/multifidelity_bench.json" <<'EOF'
import json, statistics, sys
d = json.load(open(sys.argv[1]))
print(f"cheap/expensive CPU per seed: {d['cheap_cpu_s_per_seed']:.1f} / {d['expensive_cpu_s_per_seed']:.1f} s (relative_cost {d['relative_cost']})")
print("| seed | method | stop | CPU s | CPU s to threshold | check misfit / threshold | friction | surface energy [J/m^2] | points cheap / expensive |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for r in d["runs"]:
    for m in ("expensive_only", "two_fidelity"):
        x = r[m]
        p = x["parameters"]
        f = x["fidelities"]
        pts = f"{f['cheap']['points']} / {f['expensive']['points']}" if f else "-"
        ttt = f"{x['cpu_s_to_threshold']:.0f}" if x["cpu_s_to_threshold"] >= 0 else "never"
        print(f"| {r['seed']} | {m} | {x['stop_reason']} | {x['cpu_s']:.0f} | {ttt} | {x['check_misfit']:.2f} / {x['threshold']:.2f} | "
              f"{p[0]['value']:.3f} +- {p[0]['stderr']:.3f} | {p[1]['value']:.4f} +- {p[1]['stderr']:.4f} | {pts} |")
for m in ("expensive_only", "two_fidelity"):
    print(m, "median CPU s:", statistics.median(r[m]["cpu_s"] for r in d["runs"]))
EOF
      ;;
    quick)
      REGOCAL="$BUILD/service/regocal"
      for run in 1 2; do
        /usr/bin/time -f "wall %e s, user %U s" "$REGOCAL" calibrate configs/jobs/lhs1_quick.json --db "$OUT/regocal.db" \
          --out "$OUT/lhs1-quick-$run" --threads "$THREADS" 2>&1 | tr '\r' '\n' | grep -v '^eval ' | tee "$OUT/lhs1-quick-$run.log"
      done
      python3 - "$OUT/lhs1-quick-1/result.json" "$OUT/lhs1-quick-2/result.json" <<'EOF'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
print("second run simulated:", b["evaluations_simulated"], "cached:", b["evaluations_cached"])
same = all(a["parameters"][k]["value"] == b["parameters"][k]["value"] for k in a["parameters"]) and a["misfit"] == b["misfit"]
print("same result:", same)
EOF
      ;;
    standard)
      /usr/bin/time -f "wall %e s, user %U s" "$BUILD/service/regocal" calibrate configs/jobs/lhs1.json --db "$OUT/regocal.db" \
        --out "$OUT/lhs1-standard" --threads "$THREADS" 2>&1 | tr '\r' '\n' | grep -v '^eval ' | tee "$OUT/lhs1-standard.log"
      ;;
    *) echo "unknown part '$w' (efficiency, quick, standard, multifidelity)" >&2; exit 2 ;;
  esac
done
