#!/usr/bin/env bash
# Times regocal and LIGGGHTS on the same 5,000-sphere cylinder system (Hertz-Mindlin + history +
# EPSD rolling, identical material, time step and step count), interleaved run by run so both see
# the same machine load: first 1 thread against 1 rank, then 2 threads against 2 MPI ranks.
# Writes Markdown tables to stdout (particle-steps per second, and per core). With HEAPS=N (default
# 0) it then runs bench/liggghts_backend.sh over seeds 1..N: the same repose config on both
# engines, read by our operators (the heap angles to compare). Usage (from the repo root, after
# scripts/setup.sh):
#   bash bench/side_by_side.sh [REPEATS]          HEAPS=5 bash bench/side_by_side.sh 3
set -euo pipefail
cd "$(dirname "$0")/.."
repeats=${1:-3}
heaps=${HEAPS:-0}
command -v liggghts >/dev/null || { apt-get update -qq && apt-get install -y -qq liggghts >/dev/null; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mpi=(mpirun --bind-to none)
[[ $(id -u) == 0 ]] && mpi+=(--allow-run-as-root)
echo "# $(date -u +%FT%TZ) $(nproc) cores, $(lscpu | sed -n 's/Model name: *//p'), $(liggghts -log none -h 2>/dev/null | sed -n 1p)"
for n in 1 2; do
  echo
  echo "| run | load (1 min) | regocal $n thread(s): particle-steps/s | per thread | LIGGGHTS $n rank(s): particle-steps/s | per rank | ratio |"
  echo "|---|---|---|---|---|---|---|"
  for r in $(seq 1 "$repeats"); do
    # (The engine picks its OpenMP wait policy from the runnable tasks at start: give the MPI
    # processes of the previous LIGGGHTS run time to exit, or it picks PASSIVE, the busy-machine one.)
    sleep 2
    load=$(cut -d' ' -f1 /proc/loadavg)
    ours=$(build/bench/regocal_bench --case cylinder_5000 --threads "$n" --repeats 1 | awk -F'|' '/cylinder_5000/ {gsub(/ /,"",$4); print $4}')
    launch=(liggghts)
    (( n > 1 )) && launch=("${mpi[@]}" -np "$n" liggghts)
    (cd "$work" && "${launch[@]}" -in "$OLDPWD/bench/liggghts/cylinder_5000.in" -var nsteps 20000 -var natoms 5000 -log lig.log >/dev/null)
    loop=$(awk '/^Loop time of/ {t=$4} END {print t}' "$work/lig.log")
    theirs=$(awk -v t="$loop" 'BEGIN {printf "%.3g", 5000 * 20000 / t}')
    awk -v r="$r" -v l="$load" -v o="$ours" -v t="$theirs" -v n="$n" \
      'BEGIN {printf "| %s | %s | %.3g | %.3g | %.3g | %.3g | %.2f |\n", r, l, o, o / n, t, t / n, o / t}'
  done
done
if (( heaps > 0 )); then
  echo
  bash bench/liggghts_backend.sh "$(seq -s ' ' 1 "$heaps")"
fi
