#!/usr/bin/env python3
"""The efficiency table of docs/calibration.md from bench/calibration_bench.sh efficiency's JSON:
per seed the DEM evaluations each method needed until its answer succeeded (every searched
parameter within 2 standard errors of the truth and determined, the DEM misfit within the
threshold), then the medians and the ratio surrogate / better alternative."""
import json
import statistics
import sys

d = json.load(open(sys.argv[1]))
cap = d["max_evaluations"]
methods = ("surrogate", "bobyqa", "lhs")


def count(v):
    return v if v > 0 else float("inf")


def show(v):
    return f"> {cap}" if v == float("inf") else f"{v:g}"


def answer(m, r):
    """The method's last answer: values +- errors, misfit / threshold."""
    if m == "surrogate":
        last = r["surrogate"]["budgets"][-1]
        ps, mis, thr, extra = last["parameters"], last["misfit"], last["threshold"], f" (budget {last['budget']}, {last['stop_reason']})"
    else:
        f = r[m].get("final", {})
        ps, mis, thr, extra = f.get("parameters", []), f.get("misfit", float("nan")), f.get("threshold", float("nan")), f" ({r[m]['points']} points)"
    txt = ", ".join(f"{p['value']:.4g} +- {p['stderr']:.2g}{'' if p['determined'] else ' (undetermined)'}" for p in ps)
    return f"{txt}; misfit {mis:.3g} / {thr:.3g}{extra}"


rows = {m: [] for m in methods}
print(f"truth: {d['truth']}, {d['replicates']} common seeds per point, cap {cap} evaluations")
print("| seed | surrogate | BOBYQA | LHS best-of-N |")
print("| --- | --- | --- | --- |")
for r in d["runs"]:
    for m in methods:
        rows[m].append(count(r[m]["evaluations_to_success"]))
    print(f"| {r['seed']} | " + " | ".join(show(rows[m][-1]) for m in methods) + " |")
med = {m: statistics.median(v) for m, v in rows.items()}
print("| **median** | " + " | ".join(f"**{show(med[m])}**" for m in methods) + " |")
best = min(med["bobyqa"], med["lhs"])
if med["surrogate"] == float("inf"):
    print(f"ratio surrogate / better alternative: none (the surrogate's median is beyond the cap of {cap})")
elif best == float("inf"):
    print(f"ratio surrogate / better alternative: < {med['surrogate']:g} / {cap} = {med['surrogate'] / cap:.2f} (the alternatives' medians are beyond the cap)")
else:
    print(f"ratio surrogate / better alternative: {med['surrogate']:g} / {best:g} = {med['surrogate'] / best:.2f}")
print()
for r in d["runs"]:
    print(f"seed {r['seed']} targets {r['targets']}")
    for m in methods:
        print(f"  {m}: {answer(m, r)}")
print("engine runs simulated:", d.get("engine_runs_simulated"), "CPU s:", round(d.get("engine_cpu_s", 0)))
