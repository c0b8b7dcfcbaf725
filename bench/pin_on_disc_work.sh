#!/usr/bin/env bash
# Where the pin's friction work goes, and the wear coefficient the lab's mass change asks for
# (docs/pin_on_disc.md, "Work at the pin"): runs a pin_on_disc config with and without
# wear.count_rolling_work and prints, per run, the work fractions (sliding, rolling, wear work over
# cof x F_n), the steady cof and the k that makes the predicted R15 -> R30 mass change equal the
# lab's (closed form: the wear volume is linear in k with the rigid face), beside the lab's energy
# bound k >= |dm| / (rho_PTFE x cof_lab x F_n x ds) (all friction work at the pin).
#
# usage: bench/pin_on_disc_work.sh REGOCAL CONFIG.json OUT [--set key=value ...]
#   e.g. bench/pin_on_disc_work.sh build/service/regocal configs/experiments/pin_on_disc_quick.json /tmp/pw
set -euo pipefail
[[ $# -ge 3 ]] || { sed -n 2,10p "$0"; exit 2; }
REGOCAL="$1"; CFG="$2"; OUT="$3"; shift 3
mkdir -p "$OUT"
for count in true false; do
  /usr/bin/time -f "%U %S %e" -o "$OUT/time_$count.txt" "$REGOCAL" simulate "$CFG" "$@" \
    --set "wear.count_rolling_work=$count" --threads 1 --out "$OUT/rolling_$count" > /dev/null 2> "$OUT/rolling_$count.log"
done
python3 - "$OUT" <<'EOF'
import json, sys
out = sys.argv[1]
rho, cof_lab, p_Pa, area_m2 = 2100.0, 0.2, 2e5, 64e-6   # PTFE (Table 3.10), lab cof and load (Table 3.5)
for count in ("true", "false"):
    r = json.load(open(f"{out}/rolling_{count}/result.json"))
    user, system, wall = map(float, open(f"{out}/time_{count}.txt").read().split())
    f = r["work_fractions"]
    k0 = r["physical_wear_coefficient_m3_J"]
    dm_model = r["predicted_mass_change_between_runs_g"]["R15_R30"]      # at k0
    dm_lab = r["measured_mass_change_between_runs_g"]["R15_R30"]
    k_fit = k0 * dm_lab / dm_model if dm_model != 0 else float("nan")
    ds = r["run_distances_m"]["R30"] - r["run_distances_m"]["R15"]
    k_bound = abs(dm_lab) * 1e-3 / (rho * cof_lab * p_Pa * area_m2 * ds)
    print(f"count_rolling_work={count}: cof_steady {r['cof_steady']:.3f}  fractions sliding {f['sliding']:.4f} "
          f"rolling {f['rolling']:.4f} wear work {f['wear_work']:.4f}  (friction work rate {f['friction_work_rate_J_per_m']:.4f} J/m "
          f"on the slice)  k for R15->R30 {k_fit:.3g} m^3/J  lab bound k >= {k_bound:.3g} m^3/J  "
          f"CPU {user + system:.1f} s")
EOF
