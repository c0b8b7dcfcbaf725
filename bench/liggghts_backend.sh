#!/usr/bin/env bash
# The same repose config through both backends, one run at a time (1 thread vs 1 LIGGGHTS rank),
# interleaved seed by seed so both see the same machine: the heap angles our operators read from
# each, the poured packing, wall and the LIGGGHTS loop speed (docs/scale_out.md, "The LIGGGHTS backend").
# The config: configs/experiments/repose_quick.json without its (JKR) surface energy, which the
# liggghts engine refuses. Usage (from the repo root, after scripts/setup.sh):
#   bash bench/liggghts_backend.sh [SEEDS]        (default "1 2 3")
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=${1:-"1 2 3"}
regocal=$PWD/build/service/regocal
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 - "$work" <<'PY'
import json, sys
c = json.load(open("configs/experiments/repose_quick.json"))
c["pairs"]["lhs1-lhs1"].pop("surface_energy_J_m2")
c["output"] = {"interval_s": 0.5, "vtk": False, "csv": False}
json.dump(c, open(sys.argv[1] + "/regocal.json", "w"), indent=1)
c["engine"] = "liggghts"
json.dump(c, open(sys.argv[1] + "/liggghts.json", "w"), indent=1)
PY
echo "# $(date -u +%FT%TZ) $(nproc) cores, $(lscpu | sed -n 's/Model name: *//p'), $(liggghts -log none -h 2>/dev/null | sed -n 1p)"
echo "| seed | engine | h/r deg | surface cone deg | bottom deg | column packing | grains kept | wall s | LIGGGHTS loop particle-steps/s | load before |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for s in $seeds; do
  for engine in regocal liggghts; do
    load=$(cut -d' ' -f1 /proc/loadavg)
    out=$work/$engine-$s
    "$regocal" simulate "$work/$engine.json" --set seed="$s" --threads 1 --out "$out" >/dev/null 2>"$out.err" \
      || { echo "| $s | $engine | FAILED: $(tail -1 "$out.err") |"; continue; }
    python3 - "$out/result.json" "$s" "$engine" "$load" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
a = r["angles_deg"]
pss = "%.3g" % r["liggghts"]["particle_steps_per_s"] if "liggghts" in r else "-"
print("| %s | %s | %.2f | %.2f | %.2f | %.4f | %d | %.1f | %s | %s |" % (sys.argv[2], sys.argv[3], a["h_over_r"],
      a["surface_cone"], a["bottom"], r["column_packing_fraction"], r["particles"], r["wall_s"], pss, sys.argv[4]))
PY
  done
done
