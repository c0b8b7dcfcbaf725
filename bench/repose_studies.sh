#!/usr/bin/env bash
# Angle-of-repose studies with the quick fidelity (results and commands in docs/repose.md).
# Usage: bench/repose_studies.sh [STUDY ...]   (default: all)
#   STUDY in: friction friction_rolling rolling surface_energy lift_speed wall_friction fill_height
#             fidelity size liggghts
# Environment: REGOCAL (binary, default build-repose/service/regocal), OUT (default /tmp/repose_studies),
#              JOBS (concurrent runs, default 1), THREADS (total threads, default 2).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
REGOCAL="${REGOCAL:-/work/build-repose/service/regocal}"
OUT="${OUT:-/tmp/repose_studies}"
JOBS="${JOBS:-1}"
THREADS="${THREADS:-2}"
CFG="$ROOT/configs/experiments/repose_quick.json"
PP="pairs.lhs1-lhs1"
mkdir -p "$OUT"

sweep() {  # sweep NAME PARAM VALUES [extra args...]
  local name="$1" param="$2" values="$3"; shift 3
  echo "== $name: $param = $values $*"
  /usr/bin/time -f "$name wall %e s" "$REGOCAL" sweep "$CFG" --param "$param" --values "$values" \
    --jobs "$JOBS" --threads "$THREADS" --out "$OUT/$name" "$@" | tee "$OUT/$name.txt"
}

# Dynamic friction is not set in the base config, so it equals the swept static value (the seed
# used 0.9 x static; one friction keeps the logistic fit a one-variable law).
study_friction() {
  sweep friction "$PP.sliding_friction" 0.05,0.1,0.2,0.3,0.5,0.7,0.9 \
    --set "$PP.rolling_friction=0" --set pairs.lhs1-steel_plate.rolling_friction=0
}
study_friction_rolling() {
  sweep friction_rolling "$PP.sliding_friction" 0.05,0.1,0.2,0.3,0.5,0.7,0.9 \
    --set "$PP.rolling_friction=0.1"
}
study_rolling() { sweep rolling "$PP.rolling_friction" 0,0.05,0.1,0.2,0.3,0.5; }
# Seed eq 4.2 range: 0.01-0.1 mJ/m^2 at static friction 0.1 (4.4.2).
study_surface_energy() {
  sweep surface_energy "$PP.surface_energy_J_m2" 1e-5,3e-5,5e-5,7e-5,1e-4 --set "$PP.sliding_friction=0.1"
}
study_lift_speed() { sweep lift_speed lift.speed_m_s 0.008,0.01,0.02,0.05,0.1; }
study_wall_friction() { sweep wall_friction pairs.lhs1-steel_tube.sliding_friction 0,0.2,0.5; }
study_fill_height() { sweep fill_height cylinder.fill_height_m 0.01,0.02,0.03; }
study_fidelity() { sweep fidelity fidelity '"quick","standard"' --seeds 1,2,3; }
# Particle size at fixed geometry and E (docs/coarse_graining.md).
study_size() {
  sweep size particles.size_distribution.radius_m 0.001,0.00065 --seeds 1,2 \
    --set particles.size_distribution.kind=monodisperse
}
# The LIGGGHTS deck's parameters (bench/liggghts/README.md): one friction for static and dynamic,
# no surface energy, plate rolling 0.1, lift to 35 mm at 0.01 m/s.
study_liggghts() {
  sweep liggghts "$PP.sliding_friction" 0.2,0.5,0.8 --set "$PP.surface_energy_J_m2=0" \
    --set "$PP.rolling_friction=0.1"
  for mu in 0.2 0.5 0.8; do
    "$REGOCAL" readout "$ROOT/bench/liggghts/results/final_positions_mu$mu.txt" --out "$OUT/liggghts_readout_mu$mu" \
      > "$OUT/liggghts_readout_mu$mu.json" || true
  done
}

STUDIES=("$@")
[ ${#STUDIES[@]} -eq 0 ] && STUDIES=(friction friction_rolling rolling surface_energy lift_speed wall_friction fill_height fidelity size liggghts)
for s in "${STUDIES[@]}"; do "study_$s"; done
