# Sourced by integration.sh and web_test.sh (which set REGOCAL and url): what both need to drive
# the client against a live server.

# $tmp: a scratch directory removed at exit; $pid: the server under test, killed at exit if it
# still runs (set it once the server is started).
make_scratch_dir() {
  tmp=$(mktemp -d)
  pid=""
  trap 'if [[ -n "$pid" ]] && kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid"; fi; rm -rf "$tmp"' EXIT
}

# A tiny calibration job (60 grains settling for T s per evaluation, friction searched against a
# packing target), as JSON on stdout.  settle_job NAME SIMULANT BUDGET [TARGET=0.5] [T=0.1]
settle_job() {
  jq -n --arg name "$1" --arg simulant "$2" --argjson budget "$3" --argjson target "${4:-0.5}" --argjson t "${5:-0.1}" '{
    name: $name, simulant: $simulant, budget: $budget, seed: 1,
    experiments: {settle: {
      experiment: "box_settle", seed: 1,
      materials: {regolith: {density_kg_m3: 2500, youngs_modulus_Pa: 1e7, poisson_ratio: 0.25},
                  steel: {density_kg_m3: 7950, youngs_modulus_Pa: 2e11, poisson_ratio: 0.3}},
      pairs: {"regolith-regolith": {restitution: 0.5, sliding_friction: 0.5, rolling_friction: 0.1},
              "regolith-steel": {restitution: 0.5, sliding_friction: 0.5, rolling_friction: 0.1}},
      particles: {material: "regolith", count: 60,
                  size_distribution: {kind: "uniform", min_radius_m: 0.0008, max_radius_m: 0.001}},
      box: {size_m: [0.01, 0.01, 0.02], wall_material: "steel", fill_height_m: 0.02},
      settle: {max_time_s: $t, kinetic_energy_per_particle_J: 1e-30},
      output: {interval_s: 0.05}}},
    parameters: [{name: "sliding_friction", unit: "1", bounds: [0.1, 0.9],
                  keys: [{experiment: "settle", key: "pairs.regolith-regolith.sliding_friction"}]}],
    targets: [{name: "packing", experiment: "settle", field: "packing_fraction", value: $target, sigma: 0.02, unit: "1"}]}'
}

# The job id in `regocal submit`'s output file.  job_id FILE
job_id() { sed -n 's/^submitted job \([0-9]*\):.*/\1/p' "$1"; }

# Waits up to 60 s for job ID to be running (returns either way; callers check what they need).
wait_running() {
  for _ in $(seq 1 600); do
    [[ $("$REGOCAL" jobs show "$1" --server "$url" | jq -r .state) == running ]] && return 0
    sleep 0.1
  done
}
