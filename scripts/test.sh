#!/usr/bin/env bash
# Builds regocal (installing Debian packages if missing) and runs every test: the Catch2 unit,
# physics and integration tests through CTest, then the HTTP integration script.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
jobs=$(nproc 2>/dev/null || echo 2)
ctest --test-dir build --output-on-failure -j"$jobs"
if [ -f tests/service/integration.sh ]; then
  bash tests/service/integration.sh build/service/regocal
fi
