#!/usr/bin/env bash
# Installs what regocal needs from Debian's packages (only when something is missing) and builds
# it in Release mode into ./build. Safe to run again: a no-op when everything is there.
set -euo pipefail
cd "$(dirname "$0")/.."

# openmpi-bin and libopenmpi-dev: `mpirun -np N regocal ...`, the evaluation farm (docs/scale_out.md);
# the build works without them, but CI's farm test would then skip.
# liggghts: the LIGGGHTS 3.8 backend ("engine": "liggghts", docs/scale_out.md) and the peer engine of
# bench/ (its tests need it: tests/engine/liggghts_backend_test.cpp).
packages=(build-essential cmake pkg-config libeigen3-dev libnlopt-cxx-dev libceres-dev libsqlite3-dev
          libssl-dev libcpp-httplib-dev nlohmann-json3-dev catch2 sqlite3 curl jq openmpi-bin libopenmpi-dev
          liggghts)
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
missing=()
for p in "${packages[@]}"; do installed "$p" || missing+=("$p"); done
# Optional: headless Chromium for the web page test (tests/service/web_test.sh skips without it).
want_chromium=false
installed chromium || want_chromium=true
if [ ${#missing[@]} -gt 0 ] || $want_chromium; then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq  # once, for the required packages and the optional one alike
  if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}" >&2
    $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
  fi
  if $want_chromium; then
    $SUDO apt-get install -y -qq chromium >/dev/null 2>&1 \
      || echo "setup: chromium could not be installed; the web page test will be skipped" >&2
  fi
fi

jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$jobs"
