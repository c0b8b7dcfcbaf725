#!/usr/bin/env bash
# Wall time per simulated centimetre of sliding, pin_on_disc quick vs standard, interleaved.
#
# usage: bench/pin_on_disc_timing.sh [BUILD_DIR] [REPEATS] [DISTANCE_M]
#   BUILD_DIR   build tree with service/regocal (default: build)
#   REPEATS     runs of each fidelity, interleaved quick, standard, quick, ... (default 3)
#   DISTANCE_M  sliding distance of every run (default 0.01 = 1 cm)
# Every run uses 1 thread (OMP_WAIT_POLICY=PASSIVE). The per-cm number is the `slide` stage's own
# wall time (result.json stages[].wall_s) divided by the distance in cm, so filling and settling
# (a fixed cost per run) are reported separately. Prints one row per run and the medians; the load
# average is recorded before every run because the machine may be shared.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${1:-build}"
REPEATS="${2:-3}"
DISTANCE="${3:-0.01}"
REGOCAL="$BUILD/service/regocal"
[[ -x "$REGOCAL" ]] || { echo "pin_on_disc_timing.sh: no $REGOCAL (build first)" >&2; exit 2; }
[[ "$REPEATS" =~ ^[1-9][0-9]*$ ]] || { echo "pin_on_disc_timing.sh: REPEATS must be an integer >= 1" >&2; exit 2; }
OUT="${OUT:-/tmp/pin_on_disc_timing}"
mkdir -p "$OUT"
export OMP_WAIT_POLICY=PASSIVE
rows="$OUT/rows.tsv"
printf 'fidelity\trun\tparticles\tslide_steps\tslide_wall_s\twall_per_cm_s\tfill_settle_wall_s\ttotal_wall_s\tcpu_user_s\tload_1min\n' > "$rows"
for run in $(seq 1 "$REPEATS"); do
  for fid in quick standard; do
    dir="$OUT/${fid}_$run"
    load=$(cut -d' ' -f1 /proc/loadavg)
    /usr/bin/time -f "%U" -o "$dir.time" "$REGOCAL" simulate "$ROOT/configs/experiments/pin_on_disc_$fid.json" \
      --set slide.distance_m="$DISTANCE" --threads 1 --out "$dir" > "$dir.log" 2>&1
    python3 - "$dir/result.json" "$fid" "$run" "$DISTANCE" "$(tail -1 "$dir.time")" "$load" >> "$rows" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
fid, run, dist, cpu, load = sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5]), sys.argv[6]
st = {s["name"]: s for s in r["stages"]}
slide = st["slide"]
other = sum(s["wall_s"] for n, s in st.items() if n != "slide")
print(f"{fid}\t{run}\t{r['particles']}\t{slide['steps']}\t{slide['wall_s']:.2f}\t{slide['wall_s'] / (dist * 100):.2f}\t"
      f"{other:.2f}\t{r['wall_s']:.2f}\t{cpu:.2f}\t{load}")
EOF
    tail -1 "$rows"
  done
done
python3 - "$rows" <<'EOF'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1]), delimiter="\t"))
med = {}
for fid in ("quick", "standard"):
    v = [float(r["wall_per_cm_s"]) for r in rows if r["fidelity"] == fid]
    med[fid] = statistics.median(v)
    print(f"{fid}: median wall per simulated cm {med[fid]:.1f} s over {len(v)} runs")
print(f"standard / quick: {med['standard'] / med['quick']:.2f}x")
EOF
