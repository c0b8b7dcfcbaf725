#!/usr/bin/env bash
# Angle-of-repose studies with the quick fidelity (results and commands in docs/repose.md).
# Usage: bench/repose_studies.sh [STUDY ...]   (default: all)
#   STUDY in: means timing seeds standard friction_rolling friction rolling surface_energy lift_speed
#             wall_friction fill_height liggghts liggghts_epsd2 liggghts_walls liggghts_lift
# Environment: REGOCAL (binary, default build-repose2/service/regocal), OUT (default /tmp/repose_studies),
#              JOBS (concurrent runs, default 2), THREADS (total threads, default 2, so 1 per run),
#              SEEDS (default 1,2,3).
# Every sweep writes OUT/NAME/sweep.csv (one row per value x seed) and OUT/NAME_mean.csv (seed means,
# same columns, for `regocal fit-law`), and prints mean +- sample standard deviation over seeds.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
REGOCAL="${REGOCAL:-/work/build-repose2/service/regocal}"
OUT="${OUT:-/tmp/repose_studies}"
JOBS="${JOBS:-2}"
THREADS="${THREADS:-2}"
SEEDS="${SEEDS:-1,2,3}"
CFG="$ROOT/configs/experiments/repose_quick.json"
PP="pairs.lhs1-lhs1"
mkdir -p "$OUT"

# seed_mean SWEEP.csv OUT_MEAN.csv: mean over seeds per swept value. h/r is averaged over every seed
# (it is defined on every heap); the band operators (bottom, top, sides) only over the seeds whose
# heap was valid for them (NaN when none was). A mean row is valid when at least one seed was.
seed_mean() {
  python3 - "$1" "$2" <<'EOF'
import csv, math, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
key = list(rows[0].keys())[0]
groups = {}
for r in rows:
    groups.setdefault(r[key], []).append(r)
cols = [c for c in rows[0].keys() if c.startswith("angle_")] + ["heap_height_m", "base_radius_m",
        "particles_kept", "particles_lost", "steps", "simulated_s", "wall_s"]
with open(sys.argv[2], "w", newline="") as f:
    w = csv.writer(f)
    w.writerow([key, "seed", "valid"] + cols)
    for v, g in groups.items():
        out = [v, "mean", 1 if any(r["valid"] == "1" for r in g) else 0]
        line = []
        for c in cols:
            band = c.startswith("angle_") and c != "angle_h_over_r_deg"
            xs = [float(r[c]) for r in g if r[c] not in ("", "nan") and math.isfinite(float(r[c]))
                  and (not band or r["valid"] == "1")]
            m = statistics.mean(xs) if xs else float("nan")
            out.append(m)
            if c.startswith("angle_h_over_r") or c.startswith("angle_bottom") or c == "wall_s" or c == "particles_lost":
                sd = statistics.stdev(xs) if len(xs) > 1 else float("nan")
                line.append("%s %.2f +- %.2f (n %d)" % (c, m, sd, len(xs)))
        w.writerow(out)
        print("%s=%s  valid %d/%d  %s" % (key, v, sum(r["valid"] == "1" for r in g), len(g), "  ".join(line)))
EOF
}

sweep() {  # sweep NAME PARAM VALUES [extra args...]
  local name="$1" param="$2" values="$3"; shift 3
  echo "== $name: $param = $values seeds $SEEDS $*  (load before: $(cut -d' ' -f1-3 /proc/loadavg))"
  /usr/bin/time -f "$name wall %e s user %U s" "$REGOCAL" sweep "$CFG" --param "$param" --values "$values" \
    --seeds "$SEEDS" --jobs "$JOBS" --threads "$THREADS" --out "$OUT/$name" "$@" > "$OUT/$name.txt"
  echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >> "$OUT/$name.txt"
  seed_mean "$OUT/$name/sweep.csv" "$OUT/${name}_mean.csv" | tee -a "$OUT/$name.txt"
}

# Recompute OUT/NAME_mean.csv (and print the seed means) for every OUT/NAME/sweep.csv present.
study_means() {
  for f in "$OUT"/*/sweep.csv; do
    local name; name=$(basename "$(dirname "$f")")
    echo "== $name"; seed_mean "$f" "$OUT/${name}_mean.csv"
  done
}
# Quick baseline wall / CPU time: 3 runs each at 1 and 2 threads, one at a time.
study_timing() {
  for t in 1 2; do for i in 1 2 3; do
    local l0; l0=$(cut -d' ' -f1-3 /proc/loadavg)
    /usr/bin/time -f "%e %U %S" -o "$OUT/time_t${t}_$i.txt" "$REGOCAL" simulate "$CFG" --threads "$t" \
      --out "$OUT/base_t${t}_$i" > /dev/null
    echo "threads $t run $i wall/user/sys_s $(cat "$OUT/time_t${t}_$i.txt") load_before $l0 load_after $(cut -d' ' -f1-3 /proc/loadavg)"
  done; done | tee "$OUT/timing.txt"
}
# Seed-to-seed scatter at the baseline (quick), and the standard fidelity (d 1.3 mm) at 3 seeds.
study_seeds() { SEEDS=1,2,3,4,5 sweep seeds_quick fidelity '"quick"'; }
study_standard() { SEEDS="${STANDARD_SEEDS:-1,2,3}" sweep seeds_standard fidelity '"standard"'; }
# Dynamic friction is not set in the base config, so it equals the swept static value (the seed
# used 0.9 x static; one friction keeps the logistic fit a one-variable law).
FRICTIONS=0.05,0.1,0.2,0.3,0.4,0.5,0.65,0.8,0.9
study_friction_rolling() { sweep friction_rolling "$PP.sliding_friction" "$FRICTIONS"; }
study_friction() {
  sweep friction "$PP.sliding_friction" "$FRICTIONS" \
    --set "$PP.rolling_friction=0" --set pairs.lhs1-steel_plate.rolling_friction=0
}
study_rolling() { sweep rolling "$PP.rolling_friction" 0,0.05,0.1,0.2,0.3,0.5; }
# Seed eq 4.2: 0.01-0.1 mJ/m^2 on 75 um grains at static friction 0.1 (4.4.2). Bond-number scaling
# (docs/coarse_graining.md) multiplies by (2 mm / 75 um)^2 = 711.1 for the quick size; fit with
# `--x-scale 1.40625` (= 1000 / 711.1) to read the slope in the seed's deg per (seed) mJ/m^2.
study_surface_energy() {
  sweep surface_energy "$PP.surface_energy_J_m2" 0,0.00711,0.02133,0.03556,0.04978,0.07111 \
    --set "$PP.sliding_friction=0.1"
}
study_lift_speed() { sweep lift_speed lift.speed_m_s 0.008,0.01,0.02,0.05,0.1; }
study_wall_friction() { sweep wall_friction pairs.lhs1-steel_tube.sliding_friction 0,0.25,0.5; }
study_fill_height() { sweep fill_height cylinder.fill_height_m 0.015,0.0225,0.03; }
# The LIGGGHTS deck's parameters (bench/liggghts/README.md): one friction for static and dynamic,
# no surface energy, plate rolling 0.1. liggghts_walls also gives the walls the deck's E = 1 MPa,
# nu = 0.25 (LIGGGHTS sets one E for all types); liggghts_lift lifts the rim to ~35 mm as the deck.
study_liggghts() {
  sweep liggghts "$PP.sliding_friction" 0.2,0.5,0.8 --set "$PP.surface_energy_J_m2=0"
  for f in "$ROOT"/bench/liggghts/results/final_positions_mu*.txt; do
    local b; b=$(basename "$f" .txt)
    # readout exits 1 when the heap is invalid for the band operators; its JSON is still written.
    "$REGOCAL" readout "$f" --out "$OUT/readout_$b" > "$OUT/readout_$b.json" || true
  done
}
# The deck's rolling law is LIGGGHTS `epsd2` (k_r = k_t R*^2); our default `epsd` spring is ~57x softer.
study_liggghts_epsd2() {
  sweep liggghts_epsd2 "$PP.sliding_friction" 0.2,0.5,0.8 --set "$PP.surface_energy_J_m2=0" \
    --set "$PP.rolling_model=epsd2" --set pairs.lhs1-steel_plate.rolling_model=epsd2
}
LIG_WALLS=(--set materials.steel_tube.youngs_modulus_Pa=1e6 --set materials.steel_tube.poisson_ratio=0.25
           --set materials.steel_plate.youngs_modulus_Pa=1e6 --set materials.steel_plate.poisson_ratio=0.25)
study_liggghts_walls() {
  sweep liggghts_walls "$PP.sliding_friction" 0.2,0.5,0.8 --set "$PP.surface_energy_J_m2=0" "${LIG_WALLS[@]}"
}
study_liggghts_lift() {
  sweep liggghts_lift "$PP.sliding_friction" 0.2,0.5,0.8 --set "$PP.surface_energy_J_m2=0" "${LIG_WALLS[@]}" \
    --set lift.clearance_m=0.024 --set fill.packing_fraction=0.74
}

STUDIES=("$@")
[ ${#STUDIES[@]} -eq 0 ] && STUDIES=(timing seeds standard friction_rolling friction rolling surface_energy lift_speed
                                     wall_friction fill_height liggghts liggghts_epsd2 liggghts_walls liggghts_lift)
for s in "${STUDIES[@]}"; do "study_$s"; done
