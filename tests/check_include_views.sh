#!/usr/bin/env bash
# Proves that the include views of cmake/layering.cmake do their job (run by CTest):
#  - every engine API header compiles on its own with only the API view on the include path (the
#    API is closed: it needs no engine header outside it);
#  - from the db/ and optimizer/ views an engine-internal header is not reachable, nor db/ from
#    optimizer/ (a wrong include there fails to compile).
#   bash tests/check_include_views.sh CXX VIEWS_DIR "PACKAGE_INCLUDE_DIRS" API_HEADER...
# PACKAGE_INCLUDE_DIRS: ';'-separated (nlohmann_json's, usually /usr/include).
set -uo pipefail
cxx=${1:?usage: check_include_views.sh CXX VIEWS_DIR PACKAGE_INCLUDE_DIRS API_HEADER...}
views=$2
IFS=';' read -r -a package_dirs <<< "$3"
shift 3
package_flags=()
for d in "${package_dirs[@]}"; do [[ -n $d ]] && package_flags+=("-I$d"); done
failures=0
log=$(mktemp)
# Quote includes read from stdin are also looked up in the working directory: work in an empty one.
empty=$(mktemp -d)
trap 'rm -rf "$empty" "$log"' EXIT
cd "$empty" || exit 2

compiles() {  # compiles HEADER VIEW... -> 0 when `#include "HEADER"` compiles with those views only
  local header=$1 flags=() v
  shift
  for v in "$@"; do flags+=("-I$views/$v"); done
  echo "#include \"$header\"" | "$cxx" -std=c++20 -fsyntax-only "${flags[@]}" "${package_flags[@]}" -x c++ - 2>"$log"
}

for h in "$@"; do
  if ! compiles "$h" engine_api; then
    echo "API header $h does not compile with only the API view:"
    cat "$log"
    failures=$((failures + 1))
  fi
done
for room in db optimizer; do
  for internal in engine/system/system.hpp engine/experiments/experiment.hpp engine/contact/contact_force.hpp; do
    if compiles "$internal" "room_$room" engine_api; then
      echo "$room/ can include $internal: its include view leaks engine internals"
      failures=$((failures + 1))
    fi
  done
done
if compiles db/database.hpp room_optimizer engine_api; then
  echo "optimizer/ can include db/database.hpp: its include view leaks the db room"
  failures=$((failures + 1))
fi
echo "include views: $failures failure(s)"
[[ $failures -eq 0 ]]
