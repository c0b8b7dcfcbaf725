#!/usr/bin/env bash
# Times every compile of a clean build (docs/benchmarks.md, "Build time"): configures a fresh build
# directory whose compiler launcher logs each file's seconds, builds with -j$(nproc), and prints the
# wall time, the summed compiler time per room and the slowest files.
#   bash bench/build_times.sh [BUILD_DIR [SOURCE_TREE]]
# BUILD_DIR defaults to /tmp/regocal_build_times (removed first); SOURCE_TREE to this checkout (give
# another, e.g. a `git worktree` of an older commit, to compare the two).
set -euo pipefail
dir=${1:-/tmp/regocal_build_times}
src=$(cd "${2:-$(dirname "$0")/..}" && pwd)
rm -rf "$dir"
mkdir -p "$dir"
log=$dir/compile_times.txt
launcher=$dir/time_compile.sh
cat > "$launcher" <<LAUNCH
#!/usr/bin/env bash
# Runs one compile and appends "seconds source" to $log.
src=""
for a in "\$@"; do case "\$a" in *.cpp) src="\$a";; *cmake_pch.hxx.cxx) src="\$a";; esac; done
start=\$(date +%s.%N)
"\$@"; rc=\$?
awk -v a="\$start" -v b="\$(date +%s.%N)" -v f="\$src" 'BEGIN { printf "%.2f %s\\n", b - a, f }' >> "$log"
exit \$rc
LAUNCH
chmod +x "$launcher"
cmake -S "$src" -B "$dir/build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER_LAUNCHER="$launcher" >/dev/null
start=$(date +%s)
cmake --build "$dir/build" -j"$(nproc 2>/dev/null || echo 2)" >"$dir/build.log" 2>&1
echo "clean build: $(( $(date +%s) - start )) s wall, $(wc -l < "$log") compiles"
for room in tests service optimizer engine db bench; do
  awk -v r="$src/$room/" -v name="$room" 'index($2, r) == 1 { s += $1 } END { printf "  %-9s %7.1f s of compiler\n", name, s }' "$log"
done
awk '$2 ~ /cmake_pch/ { s += $1; n++ } END { printf "  %-9s %7.1f s of compiler (%d precompiled headers)\n", "pch", s, n }' "$log"
echo "slowest files:"
sort -rn "$log" | head -10 | sed "s|$src/||; s|^|  |"
