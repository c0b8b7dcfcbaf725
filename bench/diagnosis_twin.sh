#!/bin/sh
# Full twin matrix of the model-gap diagnosis (5 noise realisations per cell) on the reduced lab
# model (15 CPU minutes, 25 min wall on the shared 2-core machine, with the refit polish); results go
# to docs/diagnosis.md by hand from twin.json.
# Usage: bench/diagnosis_twin.sh BUILD_DIR [OUT] [stylised|engine]
# (the third argument: the reduced model's coefficient set, default stylised; engine = fitted to
# the DEM's own heaps by bench/reduced_lab_signatures.sh)
set -eu
BUILD=${1:?build dir}
OUT=${2:-diagnosis-twin-full}
SET=${3:-stylised}
"$BUILD/service/regocal" diagnose-twin --replicates 5 --coefficients "$SET" --out "$OUT"
