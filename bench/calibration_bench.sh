#!/usr/bin/env bash
# Calibration benchmark (docs/calibration.md):
#   twin     DEM evaluations to reach the target misfit on the engine twin (a dry and a cohesive
#            repose heap of 4 mm grains + the rigid pin-on-disc; friction and surface energy searched,
#            k linear; tests/optimizer/calibration_engine_test.cpp): surrogate loop vs NLopt BOBYQA on
#            the DEM vs Latin-hypercube best-of-N, seeds 1..SEEDS (default 5). An evaluation is one
#            experiment config run (a new point costs 2, the pin 1 per DEM seed, noise replicates
#            count); the baselines stop at MAX_EVALUATIONS, "> cap" when never within the threshold.
#   quick    `regocal calibrate configs/jobs/lhs1_quick.json` end to end, then again (must report
#            0 simulated evaluations and the same result).
#   standard the full LHS-1 calibration at standard fidelity (configs/jobs/lhs1.json); hours.
#   multifidelity  CPU seconds of the two-fidelity loop (cheap 4 mm heaps) against expensive runs
#            alone (3 mm heaps) on the two-fidelity engine twin, seeds 1..SEEDS (default 3; ~15 min
#            of one core per seed); the table of docs/calibration.md (two-fidelity jobs).
# Usage: bench/calibration_bench.sh [twin] [quick] [standard] [multifidelity]
# Env: BUILD (default /work/build-calib), OUT (default /tmp/regocal-calibration-bench), THREADS (1),
#      SEEDS (5), MAX_EVALUATIONS (cap for the baselines, default 80: 39 points; 5 seeds ~40 min of
#      one core at load 3-4).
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
      REGOCAL_TEST_THREADS="$THREADS" REGOCAL_BENCH_SEEDS="${SEEDS:-5}" REGOCAL_BENCH_MAX_EVALUATIONS="${MAX_EVALUATIONS:-80}" \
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
med = {}
for k, v in rows.items():
    m = med[k] = statistics.median(v)
    print(f"median evaluations to threshold, {k}: {m if m != float('inf') else '> %d' % cap} over {len(v)} seeds")
best = min(med["bobyqa"], med["lhs"])
print("ratio surrogate / best alternative (medians):", med["surrogate"] / best if best != float("inf") else "< %g / %d" % (med["surrogate"], cap))
for r in d["runs"]:
    s = r["surrogate"]
    print(f"seed {r['seed']} surrogate estimate: friction {s['values'][0]:.3f} +- {s['stderr'][0]:.3g}, surface energy {s['values'][1]:.4f} +- {s['stderr'][1]:.3g} J/m^2,"
          f" k {s['values'][2]:.4g} +- {s['stderr'][2]:.2g}, threshold {s['threshold']:.3g}, check misfit {s['check_misfit']:.3g}")
print("engine runs simulated (memo shared by all methods and seeds):", d.get("engine_runs_simulated"))
EOF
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
    *) echo "unknown part '$w' (twin, quick, standard)" >&2; exit 2 ;;
  esac
done
