#!/usr/bin/env bash
# Builds regocal (installing Debian packages if missing) and runs every test: the Catch2 unit,
# physics and integration tests through CTest, then the HTTP integration script.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# Tests run two at a time (ctest -j): idle OpenMP threads must sleep, not spin, or two test
# processes with two threads each starve each other on a 2-core machine.
export OMP_WAIT_POLICY=PASSIVE
jobs=$(nproc 2>/dev/null || echo 2)
ctest --test-dir build --output-on-failure -j"$jobs"
if [ -f tests/service/integration.sh ]; then
  bash tests/service/integration.sh build/service/regocal
fi
