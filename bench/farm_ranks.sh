#!/usr/bin/env bash
# Wall time of one small calibration on 1 process and on 2 and 3 MPI ranks (docs/scale_out.md,
# "Measured on this machine"). The job: configs/jobs/box_settle_packing.json at the full
# configs/experiments/box_settle.json (2,000 grains settling 0.4 s; its `fidelity` block removed),
# with "replicates": {"count": 2} and "batch_size": 2: 6 points, 12 single runs. Every launch
# starts on a fresh database. ROUNDS rounds, the launch order reversed in every second one.
# Usage (from the repo root, after scripts/setup.sh): bash bench/farm_ranks.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-2}
regocal=$PWD/build/service/regocal
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 - "$work/job.json" <<'PY'
import json, os, sys
job = json.load(open("configs/jobs/box_settle_packing.json"))
job["fidelity"] = {"settle": {"replicates": {"count": 2}}}  # the full config, 2 common seeds
job["experiments"]["settle"] = {"config_file": os.getcwd() + "/configs/experiments/box_settle.json"}
job["batch_size"] = 2
json.dump(job, open(sys.argv[1], "w"), indent=1)
PY
mpi=(mpirun --enable-recovery --mca orte_abort_on_non_zero_status 0 --bind-to none --oversubscribe)
[[ $(id -u) == 0 ]] && mpi+=(--allow-run-as-root)
launch() {  # name -> "wall_s user_s misfit runs"
  local name=$1 dir=$work/$1-$2
  rm -rf "$dir"; mkdir -p "$dir"
  local cmd=()
  case $name in
    single) cmd=("$regocal" calibrate "$work/job.json") ;;
    threads1) cmd=("$regocal" calibrate "$work/job.json" --threads 1) ;;
    np2) cmd=("${mpi[@]}" -np 2 "$regocal" calibrate "$work/job.json") ;;
    np3) cmd=("${mpi[@]}" -np 3 "$regocal" calibrate "$work/job.json") ;;
  esac
  /usr/bin/time -f "%e %U" -o "$dir/time" "${cmd[@]}" --db "$dir/r.db" --out "$dir/out" >"$dir/log" 2>&1 || true
  local misfit runs
  misfit=$(python3 -c "import json,sys; print(repr(json.load(open(sys.argv[1]))['misfit']))" "$dir/out/result.json" 2>/dev/null || echo FAILED)
  runs=$("$regocal" runs list --db "$dir/r.db" 2>/dev/null | grep -c '"key"' || true)
  echo "$(cat "$dir/time") $misfit $runs"
}
echo "# $(date -u +%FT%TZ) $(nproc) cores, $(lscpu | sed -n 's/Model name: *//p'), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| round | launch | wall s | CPU s (user) | misfit | runs stored | load before |"
echo "|---|---|---|---|---|---|---|"
for r in $(seq 1 "$rounds"); do
  order=(single threads1 np2 np3)
  (( r % 2 == 0 )) && order=(np3 np2 threads1 single)
  for name in "${order[@]}"; do
    load=$(cut -d' ' -f1 /proc/loadavg)
    read -r wall user misfit runs <<<"$(launch "$name" "$r")"
    echo "| $r | $name | $wall | $user | $misfit | $runs | $load |"
  done
done
