#!/usr/bin/env bash
# Times two regocal binaries on one experiment config side by side: in each repetition both run at
# the same time, one thread each, each pinned to its own core (swapped every repetition), so both
# see the same load from whatever else runs on the machine. Prints per repetition the user CPU
# seconds, wall seconds and peak RSS of each, the ratio new / old of user CPU, and whether the two
# result.json are identical once the wall times are removed (cmp); then the medians of the ratio, of
# user CPU and of user CPU per step. Needs 2 cores, taskset and jq.
# Usage (from the repo root):
#   bash bench/engine_ab.sh OLD_BINARY NEW_BINARY CONFIG [REPEATS] [OUT_DIR]
set -euo pipefail
old=${1:?usage: engine_ab.sh OLD NEW CONFIG [REPEATS] [OUT_DIR]} new=${2:?} config=${3:?}
repeats=${4:-3} out=${5:-$(mktemp -d)}
mkdir -p "$out" && : >"$out/all"
export OMP_WAIT_POLICY=PASSIVE
strip_times() { jq -S 'walk(if type == "object" then del(.wall_s) else . end)' "$1"; }
steps_of() { jq '(.steps // 0) + ([.blow_up_retries[]?.message | capture("step (?<n>[0-9]+)").n | tonumber] | add // 0)' "$1"; }
echo "| rep | load (1 min) | old: user s / wall s / RSS kB | new: user s / wall s / RSS kB | new / old (user) | result.json |"
echo "|---|---|---|---|---|---|"
for r in $(seq 1 "$repeats"); do
  if [ $((r % 2)) -eq 1 ]; then c_old=0 c_new=1; else c_old=1 c_new=0; fi
  d="$out/$r"
  mkdir -p "$d"
  load=$(cut -d' ' -f1 /proc/loadavg)
  /usr/bin/time -f "%U %e %M" -o "$d/old.time" taskset -c $c_old "$old" simulate "$config" --threads 1 --out "$d/old" >/dev/null 2>&1 &
  /usr/bin/time -f "%U %e %M" -o "$d/new.time" taskset -c $c_new "$new" simulate "$config" --threads 1 --out "$d/new" >/dev/null 2>&1
  wait
  read -r u_old w_old m_old <"$d/old.time"
  read -r u_new w_new m_new <"$d/new.time"
  same=$(cmp -s <(strip_times "$d/old/result.json") <(strip_times "$d/new/result.json") && echo identical || echo DIFFERENT)
  ratio=$(awk -v a="$u_old" -v b="$u_new" 'BEGIN {printf "%.3f", b / a}')
  echo "| $r | $load | $u_old / $w_old / $m_old | $u_new / $w_new / $m_new | $ratio | $same |"
  echo "$u_old $u_new $(steps_of "$d/old/result.json") $(steps_of "$d/new/result.json")" >>"$out/all"
done
# Medians over the repetitions: of user CPU, and of user CPU per step (steps run, those of blown-up
# attempts that were retried included), which compares binaries whose realisations differ.
awk '{print $2 / $1}' "$out/all" | sort -g | awk '{r[NR]=$1} END {printf "median new / old (user CPU) %.3f\n", r[int((NR+1)/2)]}'
awk '$3 > 0 && $4 > 0 {print ($2 / $4) / ($1 / $3)}' "$out/all" | sort -g |
  awk '{r[NR]=$1} END {if (NR) printf "median new / old (user CPU per step) %.3f\n", r[int((NR+1)/2)]}'
