#!/usr/bin/env bash
# Run the LIGGGHTS peer-engine reference decks and summarise the timings.
#
# usage: bench/liggghts/run_liggghts.sh [NP] [WHAT] [REPEATS]
#   NP       MPI ranks (default 1: the binary is started directly, no mpirun)
#   WHAT     all | speed | cylinder | box | repose   (default all)
#   REPEATS  timed repetitions of each speed deck (default 3; the median is reported)
# environment:
#   LIGGGHTS     binary (default: liggghts on PATH; Debian package `liggghts`)
#   LOG_DIR      where logs and summaries go (default bench/liggghts/logs)
#   RESULTS_DIR  where repose final positions go (default bench/liggghts/results)
#   REPOSE_MUS   sliding frictions for the repose runs (default "0.2 0.5 0.8")
#   REPOSE_VARS  extra "-var name value" pairs for repose.in (default: "-var mur 0.1 -var v 0.01")
#   REPOSE_SEEDS insertion seeds for the repose runs (default: empty = the deck's own 32452843, files
#                final_positions_mu<MU>.txt); with seeds every (mu, seed) is run and the files are
#                final_positions_mu<MU>_seed<S>.txt. LIGGGHTS wants primes > 10000, e.g.
#                "32452843 49979687 67867967".
#
# Speed metric: particle-steps per second = N * steps / (LIGGGHTS "Loop time" of the timed
# run), i.e. the wall time of the timed `run` alone; the process wall time (start-up,
# insertion, output included) is listed too. /proc/loadavg is recorded before every run
# because the machine is shared.
set -euo pipefail

NP=${1:-1}
WHAT=${2:-all}
REPEATS=${3:-3}
HERE=$(cd "$(dirname "$0")" && pwd)
LOG_DIR=${LOG_DIR:-$HERE/logs}
RESULTS_DIR=${RESULTS_DIR:-$HERE/results}
REPOSE_MUS=${REPOSE_MUS:-"0.2 0.5 0.8"}
REPOSE_VARS=${REPOSE_VARS:-"-var mur 0.1 -var v 0.01"}
REPOSE_SEEDS=${REPOSE_SEEDS:-}
LIGGGHTS=${LIGGGHTS:-$(command -v liggghts || true)}

die() { echo "run_liggghts.sh: $*" >&2; exit 2; }
[[ "$NP" =~ ^[1-9][0-9]*$ ]] || die "NP must be an integer >= 1, got '$NP'"
[[ "$REPEATS" =~ ^[1-9][0-9]*$ ]] || die "REPEATS must be an integer >= 1, got '$REPEATS'"
for s in $REPOSE_SEEDS; do
  [[ "$s" =~ ^[1-9][0-9]{4,}$ ]] || die "REPOSE_SEEDS entries must be integers > 10000 (primes), got '$s'"
done
case "$WHAT" in all|speed|cylinder|box|repose) ;; *)
  die "WHAT must be one of all|speed|cylinder|box|repose, got '$WHAT'";; esac
[[ -n "$LIGGGHTS" && -x "$LIGGGHTS" ]] || die "no liggghts binary (apt-get install -y liggghts, or set LIGGGHTS)"

LAUNCH=("$LIGGGHTS")
if (( NP > 1 )); then
  command -v mpirun >/dev/null || die "NP=$NP needs mpirun"
  MPIFLAGS=(-np "$NP" --bind-to none)
  [[ $(id -u) == 0 ]] && MPIFLAGS=(--allow-run-as-root "${MPIFLAGS[@]}")
  LAUNCH=(mpirun "${MPIFLAGS[@]}" "$LIGGGHTS")
fi

mkdir -p "$LOG_DIR" "$RESULTS_DIR"
now() { date +%s.%N; }
elapsed() { python3 -c "import sys; print('%.3f' % (float(sys.argv[2]) - float(sys.argv[1])))" "$1" "$2"; }

{
  echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ) host: nproc=$(nproc) $(lscpu | grep 'Model name' | sed 's/  */ /g')"
  echo "# $( (cd "$LOG_DIR" && "$LIGGGHTS" -log none -h </dev/null 2>/dev/null || true) | sed -n 1p)"
  echo "# package: $(dpkg-query -W -f='${Package} ${Version}' liggghts 2>/dev/null || echo n/a)"
  echo "# launch: ${LAUNCH[*]}"
} > "$LOG_DIR/machine_np$NP.txt"

# run_speed NAME DECK NATOMS NSTEPS
run_speed() {
  local name=$1 deck=$2 natoms=$3 nsteps=$4
  local tsv="$LOG_DIR/${name}_np${NP}.tsv"
  printf 'case\tnp\trun\tload_1_5_15\tloop_s\tprocess_wall_s\tparticle_steps_per_s\n' > "$tsv"
  for i in $(seq 1 "$REPEATS"); do
    local log="$LOG_DIR/${name}_np${NP}_run$i.log"
    local load t0 t1 loop
    load=$(cut -d' ' -f1-3 /proc/loadavg)
    t0=$(now)
    (cd "$LOG_DIR" && "${LAUNCH[@]}" -in "$HERE/$deck" -var nsteps "$nsteps" -var natoms "$natoms" \
        -log "$log" > "$log.stdout" 2>&1) || die "$name run $i failed, see $log.stdout"
    t1=$(now)
    loop=$(awk -v n="$nsteps" '$1=="Loop" && $2=="time" && $9==n {print $4}' "$log" | tail -1)
    [[ -n "$loop" ]] || die "$name run $i: no 'Loop time ... for $nsteps steps' line in $log"
    grep -q "BENCH inserted_atoms $natoms" "$log" || die "$name run $i: not all $natoms particles inserted"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%.4e\n' "$name" "$NP" "$i" "$load" "$loop" "$(elapsed "$t0" "$t1")" \
      "$(python3 -c "print($natoms*$nsteps/$loop)")" >> "$tsv"
    tail -1 "$tsv"
  done
  python3 - "$tsv" <<'EOF'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1]), delimiter="\t"))
loops = [float(r["loop_s"]) for r in rows]
ps = [float(r["particle_steps_per_s"]) for r in rows]
print("MEDIAN %s np=%s runs=%d loop_s=%.3f particle_steps_per_s=%.4e (min %.4e max %.4e)"
      % (rows[0]["case"], rows[0]["np"], len(rows), statistics.median(loops),
         statistics.median(ps), min(ps), max(ps)))
EOF
}

run_repose() {
  local sum="$RESULTS_DIR/repose_summary_np${NP}${REPOSE_SEEDS:+_seeds}.tsv"
  # Append: earlier seeds' rows stay (a run of new seeds must not erase the record of old ones).
  [[ -s "$sum" ]] || printf 'mu\tseed\tnp\tload_1_5_15\twall_s\tangle_line\n' > "$sum"
  local seeds=${REPOSE_SEEDS:-default}
  for mu in $REPOSE_MUS; do
    for seed in $seeds; do
      local tag="mu${mu}" seedvar=()
      if [[ "$seed" != default ]]; then tag="mu${mu}_seed${seed}"; seedvar=(-var seed "$seed"); fi
      local dir="$LOG_DIR/repose_${tag}_np${NP}"
      mkdir -p "$dir"
      python3 "$HERE/make_cylinder_stl.py" "$dir/cyl.stl" --radius 0.010 --height 0.030 > "$dir/stl.txt"
      local load t0 t1
      load=$(cut -d' ' -f1-3 /proc/loadavg)
      t0=$(now)
      # shellcheck disable=SC2086  # REPOSE_VARS is a list of words on purpose
      (cd "$dir" && "${LAUNCH[@]}" -in "$HERE/repose.in" -var mu "$mu" $REPOSE_VARS "${seedvar[@]}" \
          -var stl cyl.stl -var dumpfile final_dump.txt -log repose.log > repose.stdout 2>&1) \
        || die "repose $tag failed, see $dir/repose.stdout"
      t1=$(now)
      grep -q "REPOSE WARNING" "$dir/repose.log" && echo "repose $tag: a settling stage hit its cap, see $dir/repose.log"
      local out="$RESULTS_DIR/final_positions_${tag}.txt"
      local angle
      python3 "$HERE/repose_angle.py" "$dir/final_dump.txt" --out "$out" > "$dir/angle.txt"
      angle=$(head -1 "$dir/angle.txt")
      printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$mu" "$seed" "$NP" "$load" "$(elapsed "$t0" "$t1")" "$angle" >> "$sum"
      tail -1 "$sum"
    done
  done
}

case "$WHAT" in
  all|speed|cylinder) run_speed cylinder_5000 cylinder_5000.in 5000 20000 ;;& 
  all|speed|box)      run_speed box_20000 box_20000.in 20000 10000 ;;&
  all|repose)         run_repose ;;
  *) ;;
esac
