#!/usr/bin/env bash
# Re-reads stored repose heaps with the current read-out operators (no DEM run) and prints the
# mean +- sample sd of every angle per group. Use it after a read-out change, and for the
# cross-engine table: both engines' heaps are read by the same binary.
#
# usage: bench/repose_reread.sh REGOCAL OUT.csv HEAP...
#   REGOCAL  the regocal binary
#   OUT.csv  one row per heap: group, heap file, every angle [deg], heap height and base radius [m]
#   HEAP     a repose result.json (its `heap`; e.g. SWEEP_OUT/points/0.2_seed3/result.json, group
#            "0.2") or a LIGGGHTS final_positions_mu<MU>[_seed<S>].txt (group "LIGGGHTS mu <MU>")
set -euo pipefail
[[ $# -ge 3 ]] || { echo "usage: bench/repose_reread.sh REGOCAL OUT.csv HEAP..." >&2; exit 2; }
REGOCAL="$1"; OUT="$2"; shift 2
[[ -x "$REGOCAL" ]] || { echo "repose_reread.sh: $REGOCAL is not executable" >&2; exit 2; }
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
i=0
for f in "$@"; do
  i=$((i + 1))
  # readout exits 1 for a heap that is invalid for the band operators; its JSON is still printed.
  "$REGOCAL" readout "$f" > "$TMP/$i.json" || true
  echo "$f" > "$TMP/$i.src"
done
python3 - "$TMP" "$OUT" "$i" <<'EOF'
import csv, json, os, re, statistics, sys
tmp, out, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
names = ["h_over_r", "bottom", "top", "side_left", "side_right"]
rows = []
for k in range(1, n + 1):
    src = open(os.path.join(tmp, f"{k}.src")).read().strip()
    r = json.load(open(os.path.join(tmp, f"{k}.json")))
    m = re.search(r"final_positions_mu([0-9.]+?)(_seed\d+)?\.txt$", src)
    if m:
        group = f"LIGGGHTS mu {m.group(1)}"
    else:
        d = os.path.basename(os.path.dirname(src))
        group = d.split("_seed")[0] if "_seed" in d else d
    row = {"group": group, "heap": src, "valid": r["valid"]}
    for a in names:
        row[a + "_deg"] = r["angles_deg"][a]
    row["heap_height_m"], row["base_radius_m"] = r["heap_height_m"], r["base_radius_m"]
    rows.append(row)
with open(out, "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
    w.writeheader()
    w.writerows(rows)
for g in sorted({r["group"] for r in rows}):
    sel = [r for r in rows if r["group"] == g]
    parts = []
    for a in names:
        v = [r[a + "_deg"] for r in sel if r["valid"] or a == "h_over_r"]
        sd = statistics.stdev(v) if len(v) > 1 else float("nan")
        parts.append(f"{a} {statistics.mean(v):.2f} +- {sd:.2f}" if v else f"{a} -")
    print(f"{g}: n {len(sel)}  " + "  ".join(parts))
EOF
