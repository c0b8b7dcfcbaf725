#!/usr/bin/env bash
# Read-out accuracy on synthetic cones (docs/readout_accuracy.md): per operator the largest error
# over seeds 1-8 and 1-SEEDS, mean error and sd, at 25/35/45 deg, for each grain radius given.
# usage: bench/readout_accuracy.sh BUILD_DIR [RADIUS_M ...]   (default radii 0.35e-3 0.5e-3 1e-3)
# env: SEEDS (default 40)
set -euo pipefail
BUILD="${1:?usage: bench/readout_accuracy.sh BUILD_DIR [RADIUS_M ...]}"
shift
radii=("$@")
[ ${#radii[@]} -eq 0 ] && radii=(0.35e-3 0.5e-3 1e-3)
for a in "${radii[@]}"; do
  REGOCAL_BENCH_SEEDS="${SEEDS:-40}" REGOCAL_BENCH_RADIUS_M="$a" "$BUILD/tests/test_engine" "[readout_accuracy]" | grep '^|'
done
