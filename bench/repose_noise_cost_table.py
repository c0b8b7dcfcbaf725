#!/usr/bin/env python3
"""The noise/cost table of docs/repose.md from the runs of bench/repose_noise_cost.sh.

usage: repose_noise_cost_table.py REGOCAL OUT

Every stored heap (OUT/CELL/seedN/result.json) is re-read with REGOCAL's operators (`regocal readout`),
so every cell is read by the same binary whichever engine simulated it. Per cell: grains on the plate,
median CPU seconds per run (user + system, from time.txt), and per operator the mean and the sample
sd over seeds. A band operator (bottom, top, side cuts, surface cone) counts only on heaps valid for it.
The last columns say how many seeds S the mean of h/r and of the surface cone needs for a seed sd of
the mean of 0.5 deg and 0.3 deg (S = ceil((sd / target)^2)) and what that costs in CPU seconds.
"""
import glob
import json
import math
import os
import statistics
import subprocess
import sys

OPERATORS = ["h_over_r", "bottom", "top", "side_left", "side_right", "surface_cone"]


def reread(regocal, seed_dir):
    path = os.path.join(seed_dir, "reread.json")
    if not os.path.exists(path) or os.path.getmtime(path) < os.path.getmtime(regocal):
        with open(path, "w") as f:
            subprocess.run([regocal, "readout", os.path.join(seed_dir, "result.json")], stdout=f,
                           stderr=subprocess.DEVNULL, check=False)
    with open(path) as f:
        return json.load(f)


def cell_rows(regocal, cell_dir):
    rows = []
    for result in sorted(glob.glob(os.path.join(cell_dir, "seed*", "result.json"))):
        seed_dir = os.path.dirname(result)
        r = reread(regocal, seed_dir)
        with open(os.path.join(seed_dir, "time.txt")) as f:
            user, system = map(float, f.read().split()[:2])
        with open(result) as f:
            res = json.load(f)
        rows.append({"readout": r, "cpu_s": user + system, "grains": res["particles_kept"]})
    return rows


def seeds_needed(sd, target):
    return max(1, math.ceil((sd / target) ** 2)) if sd > 0 else 1


def summarize(name, rows):
    cpu = statistics.median(r["cpu_s"] for r in rows)
    out = {"cell": name, "runs": len(rows), "grains": statistics.mean(r["grains"] for r in rows), "cpu_s": cpu}
    for op in OPERATORS:
        vals = [r["readout"]["angles_deg"][op] for r in rows if op == "h_over_r" or r["readout"]["valid"]]
        out[op] = (statistics.mean(vals) if vals else float("nan"),
                   statistics.stdev(vals) if len(vals) > 1 else float("nan"), len(vals))
    for op in ("h_over_r", "surface_cone"):
        sd = out[op][1]
        for target in (0.5, 0.3):
            s = seeds_needed(sd, target) if math.isfinite(sd) else float("nan")
            out[f"{op}_S{target}"] = (s, s * cpu if math.isfinite(sd) else float("nan"))
    return out


def main():
    regocal, out_dir = sys.argv[1], sys.argv[2]
    cells = sorted(d for d in os.listdir(out_dir) if os.path.isdir(os.path.join(out_dir, d)))
    print("| cell | runs | grains | CPU s / run | " + " | ".join(OPERATORS) +
          " | h/r: S, CPU s for 0.5 / 0.3 deg | surface cone: S, CPU s for 0.5 / 0.3 deg |")
    print("|" + "---|" * (len(OPERATORS) + 6))
    for name in cells:
        rows = cell_rows(regocal, os.path.join(out_dir, name))
        if not rows:
            continue
        s = summarize(name, rows)
        ops = []
        for op in OPERATORS:
            m, sd, n = s[op]
            ops.append(f"{m:.2f} +- {sd:.2f}" + ("" if n == s["runs"] else f" ({n})"))
        need = []
        for op in ("h_over_r", "surface_cone"):
            a, b = s[f"{op}_S0.5"], s[f"{op}_S0.3"]
            need.append(f"{a[0]}, {a[1]:.0f} / {b[0]}, {b[1]:.0f}")
        print(f"| {name} | {s['runs']} | {s['grains']:.0f} | {s['cpu_s']:.1f} | " + " | ".join(ops) + " | " +
              " | ".join(need) + " |")


if __name__ == "__main__":
    main()
