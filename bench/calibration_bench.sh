#!/usr/bin/env bash
# Calibration benchmark (docs/calibration.md):
#   twin     DEM evaluations to reach the target misfit on the engine twin (3 mm-grain heap + rigid
#            pin-on-disc, tests/optimizer/calibration_engine_test.cpp): surrogate loop vs NLopt
#            BOBYQA on the DEM vs Latin-hypercube best-of-N, seeds 1..SEEDS (default 5).
#   quick    `regocal calibrate configs/jobs/lhs1_quick.json` end to end, then again (must report
#            0 simulated evaluations and the same result).
#   standard the full LHS-1 calibration at standard fidelity (configs/jobs/lhs1.json); hours.
# Usage: bench/calibration_bench.sh [twin] [quick] [standard]
# Env: BUILD (default /work/build-calib), OUT (default /tmp/regocal-calibration-bench), THREADS (1),
#      SEEDS (5), MAX_EVALUATIONS (cap for the baselines, default 60).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${BUILD:-/work/build-calib}"
OUT="${OUT:-/tmp/regocal-calibration-bench}"
THREADS="${THREADS:-1}"
mkdir -p "$OUT"
cd "$ROOT"
what=("$@")
[ ${#what[@]} -eq 0 ] && what=(twin quick)

for w in "${what[@]}"; do
  echo "== $w: $(date -u +%FT%TZ), load: $(uptime | sed 's/.*load average: //')"
  case "$w" in
    twin)
      REGOCAL_TEST_THREADS="$THREADS" REGOCAL_BENCH_SEEDS="${SEEDS:-5}" REGOCAL_BENCH_MAX_EVALUATIONS="${MAX_EVALUATIONS:-60}" \
        REGOCAL_BENCH_OUT="$OUT/twin_bench.json" /usr/bin/time -v "$BUILD/tests/test_optimizer" "[calibration_bench]" \
        2> "$OUT/twin_bench.time" | tee "$OUT/twin_bench.log"
      grep -E "Elapsed|Maximum resident" "$OUT/twin_bench.time" || true
      python3 - "$OUT/twin_bench.json" <<'EOF'
import json, statistics, sys
d = json.load(open(sys.argv[1]))
cap = d["max_evaluations"]
def n(v):  # never reached within the cap: counted as "> cap"
    return v if v > 0 else float("inf")
rows = {"surrogate": [], "bobyqa": [], "lhs": []}
for r in d["runs"]:
    rows["surrogate"].append(n(r["surrogate"]["evaluations_to_threshold"]))
    rows["bobyqa"].append(n(r["bobyqa"]["evaluations_to_threshold"]))
    rows["lhs"].append(n(r["lhs"]["evaluations_to_threshold"]))
    print(f"seed {r['seed']}: surrogate {r['surrogate']['evaluations_to_threshold']} (stopped after {r['surrogate']['evaluations_total']}, {r['surrogate']['stop_reason']}),"
          f" bobyqa {r['bobyqa']['evaluations_to_threshold']} (best {r['bobyqa']['best_misfit']:.3g}), lhs {r['lhs']['evaluations_to_threshold']} (best {r['lhs']['best_misfit']:.3g})")
for k, v in rows.items():
    m = statistics.median(v)
    print(f"median evaluations to threshold, {k}: {m if m != float('inf') else '> %d' % cap} over {len(v)} seeds")
print("engine runs simulated (memo shared by all methods and seeds):", d.get("engine_runs_simulated"))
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
    *) echo "unknown part '$w' (twin, quick, standard)" >&2; exit 2 ;;
  esac
done
