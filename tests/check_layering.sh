#!/usr/bin/env bash
# Checks every `#include "..."` of the product's sources against the rooms' layering
# (docs/architecture.md, "Rooms and what each may include"). Run by CTest ("layering: ..."):
#   bash tests/check_layering.sh SOURCE_DIR API_HEADER...
# The API headers (the engine's public face) come from engine/CMakeLists.txt, so the list lives in
# one place. Prints every violation as file:line: include (rule) and exits 1 if there is any.
#
# The compiler enforces the db/ and optimizer/ part too (their include views, cmake/layering.cmake);
# this script also covers the engine's inner rooms, bench/ and the API headers themselves, and says
# which rule a wrong include breaks.
set -euo pipefail
src=${1:?usage: check_layering.sh SOURCE_DIR API_HEADER...}
shift
api=("$@")
[[ ${#api[@]} -gt 0 ]] || { echo "check_layering.sh: no API headers given" >&2; exit 2; }

# What each engine room may include besides its own files, lowest room first. A word is an engine
# room (engine/<room>/...), a path is one header. The order is the build-up of a run: geometry and
# laws, then the integrator, then output, read-outs, experiments and the seam over them.
declare -A engine_may=(
  [core]=""
  [config]="core"
  [contact]="core"
  [particles]="core config"
  [walls]="core config"
  [materials]="core config contact"
  [neighbor]="core contact particles"
  [wear]="core config walls"
  [system]="core config contact materials neighbor particles walls wear"
  [io]="core config contact materials neighbor particles walls wear system"
  [readout]="core config io"
  # Experiments implement the seam's canonical form and take its RunContext.
  [experiments]="core config contact materials neighbor particles walls wear system io readout engine/evaluator/evaluator.hpp"
  # The LIGGGHTS backend reads the repose experiment's config and result (repose_config.hpp), the
  # read-outs and the output writers, and is an Evaluator (with replicates and batch directories).
  [liggghts]="core config contact materials neighbor particles walls wear system io readout experiments engine/evaluator/evaluator.hpp engine/evaluator/replicates.hpp engine/evaluator/concurrency.hpp"
  [evaluator]="core config contact materials neighbor particles walls wear system io readout experiments liggghts"
)

is_api() {
  local h
  for h in "${api[@]}"; do [[ $1 == "$h" ]] && return 0; done
  return 1
}

# allowed FILE INCLUDE -> 0 when FILE may include INCLUDE; sets `rule` to the rule applied.
allowed() {
  local file=$1 inc=$2 room sub target_sub w
  room=${file%%/*}
  # Headers of the standard library or of packages are written <...> and never reach here.
  if [[ $file == engine/* ]] && is_api "$file"; then
    rule="an engine API header includes only API headers"
    is_api "$inc"
    return
  fi
  case $room in
    engine)
      sub=${file#engine/}; sub=${sub%%/*}
      rule="engine/$sub may include engine/{$(echo ${engine_may[$sub]-} | tr ' ' ',')}"
      [[ -n ${engine_may[$sub]+set} ]] || { rule="engine/$sub is not a known engine room (add it to tests/check_layering.sh)"; return 1; }
      [[ $inc == engine/* ]] || { rule="the engine knows nothing of db/, optimizer/, service/"; return 1; }
      target_sub=${inc#engine/}; target_sub=${target_sub%%/*}
      [[ $target_sub == "$sub" ]] && return 0
      for w in ${engine_may[$sub]}; do
        [[ $w == "$target_sub" || $w == "$inc" ]] && return 0
      done
      return 1
      ;;
    db | optimizer)
      rule="$room/ may include $room/ and the engine API (${api[*]})"
      [[ $inc == "$room"/* ]] && return 0
      is_api "$inc"
      return
      ;;
    bench)
      rule="bench/ times the engine: engine/ only"
      [[ $inc == engine/* ]]
      return
      ;;
    service)
      rule="service/ may include every room"
      return 0
      ;;
  esac
  rule="unknown room"
  return 1
}

cd "$src"
violations=0
checked=0
while IFS= read -r -d '' file; do
  file=${file#./}
  while IFS=: read -r line inc; do
    checked=$((checked + 1))
    if ! allowed "$file" "$inc"; then
      echo "$file:$line: #include \"$inc\" breaks: $rule"
      violations=$((violations + 1))
    fi
  done < <(grep -n -E '^[[:space:]]*#[[:space:]]*include[[:space:]]*"' "$file" |
           sed -E 's/^([0-9]+):[[:space:]]*#[[:space:]]*include[[:space:]]*"([^"]*)".*/\1:\2/' || true)
done < <(find engine db optimizer service bench -name '*.hpp' -print0 -o -name '*.cpp' -print0)

for h in "${api[@]}"; do
  [[ -f $h ]] || { echo "API header $h does not exist"; violations=$((violations + 1)); }
done
echo "checked $checked includes: $violations violation(s)"
[[ $violations -eq 0 ]]
