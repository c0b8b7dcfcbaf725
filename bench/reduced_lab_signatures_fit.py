#!/usr/bin/env python3
"""Fit the reduced lab model's "engine" coefficients to the DEM cells of
bench/reduced_lab_signatures.sh (usage: reduced_lab_signatures_fit.py OUT_DIR JSON_OUT).

The reduced repose model (optimizer/diagnosis/reduced_lab.hpp) is additive in its effects; per
read-out y (h/r, bottom slope, apex, column packing):
    y = offset + friction_scale * phi(mu_s) + friction_linear * mu_s
        + rolling * (1 - exp(-mu_r / rolling_saturation))
        + cohesion * (E_mJ_m2^p - (1e-4)^p) + width * w^q
with phi the seed's logistic law (eq 4.1; the stylised set's friction shape). Each effect's
coefficients are fitted per read-out by weighted least squares over every cell mean (each cell
one change from the base; weights 1 / SE^2 of the mean, SE floored): friction linear in mu_s (the
engine's heap grows linearly over 0.25-0.7, not along eq 4.1's saturating curve: friction_scale 0;
the packing flattens, and gets eq 4.1's shape beside the linear term). Three shapes are shared by
the read-outs and chosen on a grid by the summed chi-square: the rolling saturation, the cohesion
exponent p and the width exponent q (1-3: the packing and the bottom slope move about 4x more from
w 0.3 to 0.6 than from 0 to 0.3). The model's seed scatter per read-out is the median over the
cells of the cell's seed sd (the cohesive cells scatter 2-4x more than the dry ones; a mean would
give every dry heap their scatter).
"""
import json
import math
import os
import statistics
import sys

READOUTS = [("h_over_r", "angles_deg.h_over_r"), ("bottom", "angles_deg.bottom"), ("top", "angles_deg.top"),
            ("packing", "column_packing_fraction")]


def phi(mu):  # the seed's logistic friction law, eq 4.1 (section 4.4.2)
    return 41.22 / (1.0 + math.exp(-6.11 * (mu - 0.12))) + 1.88


def field(result, dotted):
    v = result
    for k in dotted.split("."):
        v = v[k]
    return float(v)


def load(out):
    cells = []
    for line in open(os.path.join(out, "cells.txt")):
        name, mu, mur, gamma, w = line.split()
        seeds = []
        cell_dir = os.path.join(out, name)
        for s in sorted(os.listdir(cell_dir)) if os.path.isdir(cell_dir) else []:
            path = os.path.join(cell_dir, s, "result.json")
            if not os.path.exists(path):
                continue
            r = json.load(open(path))
            cpu = sum(float(x) for x in open(os.path.join(cell_dir, s, "cpu_s")).read().split())
            seeds.append({"seed": s, "values": {n: field(r, f) for n, f in READOUTS}, "cpu_s": cpu})
        if not seeds:
            sys.exit(f"cell {name}: no results in {cell_dir}")
        cell = {"name": name, "sliding_friction": float(mu), "rolling_friction": float(mur),
                "surface_energy_lab_J_m2": float(gamma), "relative_width": float(w), "seeds": len(seeds),
                "cpu_s_median": statistics.median(x["cpu_s"] for x in seeds), "mean": {}, "sd": {}}
        for n, _ in READOUTS:
            vals = [x["values"][n] for x in seeds]
            cell["mean"][n] = statistics.fmean(vals)
            cell["sd"][n] = statistics.stdev(vals) if len(vals) > 1 else 0.0
        cells.append(cell)
    return cells


def solve(a, b):
    """Gaussian elimination with partial pivoting (a: n x n, b: n)."""
    n = len(b)
    m = [row[:] + [bi] for row, bi in zip(a, b)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        m[col], m[piv] = m[piv], m[col]
        for r in range(col + 1, n):
            f = m[r][col] / m[col][col]
            for k in range(col, n + 1):
                m[r][k] -= f * m[col][k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (m[r][n] - sum(m[r][k] * x[k] for k in range(r + 1, n))) / m[r][r]
    return x


def weighted_lstsq(rows, ys, weights):
    k = len(rows[0])
    a = [[sum(w * r[i] * r[j] for r, w in zip(rows, weights)) for j in range(k)] for i in range(k)]
    b = [sum(w * r[i] * y for r, y, w in zip(rows, ys, weights)) for i in range(k)]
    return solve(a, b)


SE_FLOOR = {"h_over_r": 0.2, "bottom": 0.2, "top": 0.2, "packing": 0.0005}


# The packing falls with friction along a flattening curve (0.565 / 0.546 / 0.535 at mu_s 0.25 /
# 0.45 / 0.70), so it gets eq 4.1's shape beside the linear term; the angles grow linearly.
CURVED_FRICTION = {"packing"}


def design_row(c, sat, p, q, n):
    row = [1.0, c["sliding_friction"], 1.0 - math.exp(-c["rolling_friction"] / sat),
           (1e3 * c["surface_energy_lab_J_m2"]) ** p - 1e-4 ** p, c["relative_width"] ** q]
    return row + [phi(c["sliding_friction"])] if n in CURVED_FRICTION else row


def fit(cells):
    """One weighted least-squares fit over every cell per read-out (weights: 1 / SE^2 of the cell
    mean, SE floored), the two shape parameters shared by the read-outs and chosen on a grid by the
    summed chi-square."""
    best = None
    for i in range(2, 101):
        sat = 0.02 * i
        for j in range(2, 41):
          for q in (1.0, 1.5, 2.0, 2.5, 3.0):
            p = 0.05 * j
            chi2, coef = 0.0, {}
            for n, _ in READOUTS:
                rows = [design_row(c, sat, p, q, n) for c in cells]
                ys = [c["mean"][n] for c in cells]
                ws = [1.0 / max(c["sd"][n] / math.sqrt(c["seeds"]), SE_FLOOR[n]) ** 2 for c in cells]
                x = weighted_lstsq(rows, ys, ws)
                chi2 += sum(w * (y - sum(a * b for a, b in zip(r, x))) ** 2 for r, y, w in zip(rows, ys, ws))
                coef[n] = {"offset": x[0], "friction_scale": x[5] if len(x) > 5 else 0.0, "friction_linear": x[1],
                           "rolling": x[2], "cohesion": x[3], "width": x[4]}
            if best is None or chi2 < best[0]:
                best = (chi2, sat, p, q, coef)
    chi2, sat, p, q, coef = best
    pooled = {n: statistics.median([c["sd"][n] for c in cells]) for n, _ in READOUTS}
    print(f"fit: chi-square {chi2:.1f} over {4 * len(cells)} cell means, {4 * 5 + len(CURVED_FRICTION) + 3} coefficients")
    return coef, sat, p, q, pooled


def model(coef, sat, p, q, c, n):
    k = coef[n]
    return (k["offset"] + k["friction_scale"] * phi(c["sliding_friction"]) + k["friction_linear"] * c["sliding_friction"]
            + k["rolling"] * (1.0 - math.exp(-c["rolling_friction"] / sat))
            + k["cohesion"] * ((1e3 * c["surface_energy_lab_J_m2"]) ** p - 1e-4 ** p) + k["width"] * c["relative_width"] ** q)


def main():
    out, json_out = sys.argv[1], sys.argv[2]
    cells = load(out)
    coef, sat, p, q, pooled = fit(cells)
    print("| cell | seeds | CPU s (median) | h/r deg | bottom deg | apex deg | packing | model h/r / bottom / apex / packing |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for c in cells:
        m = [model(coef, sat, p, q, c, n) for n, _ in READOUTS]
        c["model"] = {n: v for (n, _), v in zip(READOUTS, m)}
        print(f"| {c['name']} | {c['seeds']} | {c['cpu_s_median']:.1f} | " +
              " | ".join(f"{c['mean'][n]:.{4 if n == 'packing' else 2}f} ({c['sd'][n]:.{4 if n == 'packing' else 2}f})"
                         for n, _ in READOUTS) +
              f" | {m[0]:.2f} / {m[1]:.2f} / {m[2]:.2f} / {m[3]:.4f} |")
    print("\nrolling saturation:", round(sat, 3), " cohesion exponent:", round(p, 3), " width exponent:", q)
    for n, _ in READOUTS:
        print(n, {k: float(f"{v:.5g}") for k, v in coef[n].items()}, "pooled seed sd", f"{pooled[n]:.4g}")
    print("\nC++ (optimizer/diagnosis/reduced_lab.cpp, between ENGINE_FIT_BEGIN and ENGINE_FIT_END):")
    for n, _ in READOUTS:
        k = coef[n]
        print(f"    c.{n} = {{{k['offset']:.6g}, {k['friction_scale']:.6g}, {k['friction_linear']:.6g}, {k['rolling']:.6g}, "
              f"{k['cohesion']:.6g}, {k['width']:.6g}, {pooled[n]:.6g}}};")
    print(f"    c.rolling_saturation = {sat:.6g};")
    print(f"    c.cohesion_exponent = {p:.6g};")
    print(f"    c.width_exponent = {q:.6g};")
    json.dump({"source": "bench/reduced_lab_signatures.sh run && bench/reduced_lab_signatures.sh fit",
               "engine_version": json.load(open(os.path.join(out, "base", "seed1", "result.json")))["engine_version"],
               "rolling_saturation": sat, "cohesion_exponent": p, "width_exponent": q, "coefficients": coef, "pooled_seed_sd": pooled, "cells": cells},
              open(json_out, "w"), indent=1)
    print("written:", json_out)


if __name__ == "__main__":
    main()
