#!/usr/bin/env bash
# Two threads against one, with the OpenMP wait policy the product picks on an idle machine
# (GOMP_SPINCOUNT=1e7, engine/evaluator/concurrency.hpp) and with OMP_WAIT_POLICY=PASSIVE (what
# it picks when anything else is runnable), interleaved run by run (docs/benchmarks.md, "Two
# threads"). Workloads: regocal_bench's 5,000-grain cylinder (particle-steps/s) and the quick repose
# run (configs/experiments/repose_quick.json, wall s). Usage: bash bench/wait_policy.sh [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
repeats=${1:-3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -c "
import json; c = json.load(open('configs/experiments/repose_quick.json'))
c['output'] = {'vtk': False, 'csv': False, 'interval_s': 1}; json.dump(c, open('$work/rq.json', 'w'))"
echo "# $(date -u +%FT%TZ) $(nproc) cores, $(lscpu | sed -n 's/Model name: *//p')"
echo "| repeat | workload | threads | policy | result | load before |"
echo "|---|---|---|---|---|---|"
for r in $(seq 1 "$repeats"); do
  for case in "1 GOMP_SPINCOUNT=10000000" "2 GOMP_SPINCOUNT=10000000" "2 OMP_WAIT_POLICY=PASSIVE"; do
    set -- $case
    load=$(cut -d' ' -f1 /proc/loadavg)
    pss=$(env "$2" build/bench/regocal_bench --case cylinder_5000 --threads "$1" --repeats 1 | awk -F'|' '/cylinder_5000/ {gsub(/ /,"",$4); print $4}')
    echo "| $r | cylinder_5000 | $1 | $2 | $pss particle-steps/s | $load |"
  done
  for case in "1 GOMP_SPINCOUNT=10000000" "2 GOMP_SPINCOUNT=10000000" "2 OMP_WAIT_POLICY=PASSIVE"; do
    set -- $case
    load=$(cut -d' ' -f1 /proc/loadavg)
    env "$2" /usr/bin/time -f "%e %U" -o "$work/t" build/service/regocal simulate "$work/rq.json" --threads "$1" --out "$work/o" >/dev/null 2>&1
    read -r wall user <"$work/t"
    echo "| $r | repose quick | $1 | $2 | $wall s wall, $user s CPU | $load |"
  done
done
