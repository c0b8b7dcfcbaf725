#!/usr/bin/env python3
"""Markdown table of a twin matrix (twin.json of `regocal diagnose-twin`, reduced or --engine):
one row per (hidden truth, magnitude), the verdicts over its realisations, then the summary line.
usage: bench/twin_table.py TWIN.json"""
import json
import statistics
import sys
from collections import OrderedDict

j = json.load(open(sys.argv[1]))
cells = OrderedDict()
for c in j["cases"]:
    cells.setdefault((c["truth"], c["magnitude_sigma"]), []).append(c)
print("| hidden truth | m (RMS sigma) | reached (RMS sigma, median) | peak sigma (median) | right verdict (the truth; unattributed for none/missing) "
      "| other verdicts | base model flagged |")
print("|---|---|---|---|---|---|---|")
for (truth, m), cs in cells.items():
    right = "unattributed" if truth in ("none", "missing") else truth
    ok = sum(c["verdict"] == right for c in cs)
    others = OrderedDict()
    for c in cs:
        if c["verdict"] != right:
            others[c["verdict"]] = others.get(c["verdict"], 0) + 1
    other = ", ".join(f"{v} x{n}" for v, n in others.items()) or "-"
    flagged = sum(bool(c["gap_flagged"]) for c in cs)
    reached = statistics.median(c["achieved_sigma"] for c in cs)
    peak = statistics.median(c["peak_sigma"] for c in cs)
    print(f"| {truth} | {m:g} | {reached:.2f} | {peak:.2f} | {ok} / {len(cs)} | {other} | {flagged} / {len(cs)} |")
recall = ", ".join(f"{k.replace('_sigma', ' sigma')}: {v:.2f}" for k, v in j["recall"].items())
print(f"\nRecall ({recall}); false-flag rate {j['false_flag_rate']:.2f}; confident-wrong rate {j['wrong_attribution_rate']:.3f}; "
      f"{len(j['cases'])} diagnoses{'' if j.get('complete', True) else ' (matrix not complete)'}, {j['simulated']} model runs simulated by "
      f"the diagnoses and {j.get('data_simulated', 0)} to make the data in this invocation (a twin replayed from the run cache counts 0; "
      f"refits: {j['refits']}).")
