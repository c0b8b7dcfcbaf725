#!/usr/bin/env bash
# Times regocal and LIGGGHTS on the same 5,000-sphere cylinder system (Hertz-Mindlin + history +
# EPSD rolling, identical material, time step and step count), interleaved run by run so both see
# the same machine load. Writes a Markdown table to stdout. Usage (from the repo root, after
# scripts/setup.sh):
#   bash bench/side_by_side.sh [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
repeats=${1:-3}
command -v liggghts >/dev/null || { apt-get update -qq && apt-get install -y -qq liggghts >/dev/null; }
work=$(mktemp -d)
echo "| run | load (1 min) | regocal 1 thread: particle-steps/s | LIGGGHTS 1 rank: particle-steps/s |"
echo "|---|---|---|---|"
for r in $(seq 1 "$repeats"); do
  load=$(cut -d' ' -f1 /proc/loadavg)
  ours=$(build/bench/regocal_bench --case cylinder_5000 --threads 1 --repeats 1 | awk -F'|' '/cylinder_5000/ {gsub(/ /,"",$4); print $4}')
  (cd "$work" && liggghts -in "$OLDPWD/bench/liggghts/cylinder_5000.in" -var nsteps 20000 -var natoms 5000 -log lig.log >/dev/null)
  loop=$(awk '/^Loop time of/ {t=$4} END {print t}' "$work/lig.log")
  theirs=$(awk -v t="$loop" 'BEGIN {printf "%.3g", 5000 * 20000 / t}')
  echo "| $r | $load | $ours | $theirs |"
done
rm -rf "$work"
