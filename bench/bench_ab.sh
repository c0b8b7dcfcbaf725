#!/usr/bin/env bash
# Times two regocal_bench binaries on one case side by side: in each repetition both run at the
# same time, one thread each, each pinned to its own core (swapped every repetition), so both see
# the same load; prints particle-steps/s of each and the ratio new / old, then the medians.
# Usage (from the repo root): bash bench/bench_ab.sh OLD_BENCH NEW_BENCH CASE [REPEATS] [STEPS]
set -euo pipefail
old=${1:?usage: bench_ab.sh OLD NEW CASE [REPEATS] [STEPS]} new=${2:?} case=${3:?}
repeats=${4:-3} steps=${5:-10000}
export OMP_WAIT_POLICY=PASSIVE
out=$(mktemp -d)
echo "| rep | load (1 min) | old particle-steps/s | new particle-steps/s | new / old |"
echo "|---|---|---|---|---|"
for r in $(seq 1 "$repeats"); do
  if [ $((r % 2)) -eq 1 ]; then c_old=0 c_new=1; else c_old=1 c_new=0; fi
  load=$(cut -d' ' -f1 /proc/loadavg)
  taskset -c $c_old "$old" --case "$case" --threads 1 --repeats 1 --steps "$steps" >"$out/old" &
  taskset -c $c_new "$new" --case "$case" --threads 1 --repeats 1 --steps "$steps" >"$out/new"
  wait
  a=$(tail -1 "$out/old" | cut -d'|' -f4 | tr -d ' ') b=$(tail -1 "$out/new" | cut -d'|' -f4 | tr -d ' ')
  echo "$a $b" >>"$out/all"
  echo "| $r | $load | $a | $b | $(awk -v a="$a" -v b="$b" 'BEGIN {printf "%.3f", b / a}') |"
done
sort -g -k1 "$out/all" | awk '{o[NR]=$1} END {printf "median old %.3g\n", o[int((NR+1)/2)]}'
sort -g -k2 "$out/all" | awk '{n[NR]=$2} END {printf "median new %.3g\n", n[int((NR+1)/2)]}'
awk '{print $2/$1}' "$out/all" | sort -g | awk '{r[NR]=$1} END {printf "median ratio new / old %.3f\n", r[int((NR+1)/2)]}'
