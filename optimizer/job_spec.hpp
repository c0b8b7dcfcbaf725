#pragma once
// A calibration job: which experiments to run, which config keys the calibrated parameters set,
// which measured result fields they must reproduce, and the budget. Read from JSON through
// FieldReader, so every error names the offending field (e.g. "targets[1].sigma").
//
// {
//   "name": "JSC-1A repose", "simulant": "JSC-1A",
//   "experiments": {"repose": {"config_file": "configs/repose.json"}},   // or an inline config
//   "parameters": [{"name": "mu_s", "unit": "1", "bounds": [0.1, 0.9],
//                   "keys": [{"experiment": "repose", "key": "pairs.regolith-regolith.friction"}],
//                   "log_scale": false, "solve": "search" | "linear"}],
//   "fixed":    {"repose": {"dotted.key": value}},   // applied to the base config
//   "fidelity": {"repose": {"dotted.key": value}},   // resolution knobs (particle count, duration),
//                                                    // applied after `fixed`, reported with the result
//   "targets": [{"name": "repose angle", "experiment": "repose", "field": "angles_deg.h_over_r",
//                "value": 38.0, "sigma": 1.0, "unit": "deg", "noise_sd": 0.3,
//                "depends_linearly_on": "k_wear"}],
//   "cheap_fidelity": {"relative_cost": 0.12, "experiments": {"repose": {"dotted.key": value}}},
//   "held_parameters": [{"name": "surface_energy_J_m2", "unit": "J/m^2", "value": 1e-7,
//                        "keys": [{"experiment": "repose", "key": "pairs.regolith-regolith.surface_energy_J_m2"}],
//                        "why": "one repose angle cannot separate friction from cohesion"}],
//   "budget": 30, "seed": 1, "noise_seeds": 2, "noise_seed_key": "seed", "batch_size": 2
//   (batch_size: default the number of cores; noise_seeds: default 0, and not needed when the
//   experiments run replicates, whose seed sds give the noise floor)
// }
#include <map>
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"

namespace regocal {

struct ParameterKey {
  std::string experiment;
  std::string key;  // dotted key in that experiment's config
};

struct ParameterSpec {
  std::string name, unit;
  double lower = 0.0, upper = 0.0;
  std::vector<ParameterKey> keys;
  bool linear = false;     // solved in closed form, not searched
  bool log_scale = false;  // searched uniformly in log(value)
  double reference = 0.0;  // linear parameters: the value k0 the experiments run with
};

// A parameter the job deliberately does not calibrate: its keys are set to `value` (after `fixed`,
// before `fidelity`), and the result reports it with the reason, so a reader sees what was held and
// why (e.g. a job built from a simulant sheet with too few measurements to determine it).
struct HeldParameterSpec {
  std::string name, unit, why;
  double value = 0.0;
  std::vector<ParameterKey> keys;
};

struct TargetSpec {
  std::string name, experiment, field, unit;
  double value = 0.0, sigma = 1.0;
  double noise_sd = 0.0;             // known seed-to-seed scatter of the simulated field (0 = unknown)
  std::string depends_linearly_on;   // name of a linear parameter, or empty
};

// An optional cheap fidelity of some of the job's experiments (e.g. a smaller heap): the loop is
// then the two-fidelity one (optimizer/multifidelity_loop.hpp). A point at the cheap fidelity runs
// only these experiments, each with its overrides applied after `fidelity`; their targets are
// co-kriged, the others' learnt from expensive runs alone.
struct CheapFidelitySpec {
  std::map<std::string, json> experiments;  // id -> {dotted key: value}
  // CPU of a point at the cheap fidelity over a point at the expensive one, in (0, 1): its cost in
  // the budget and in the loop's cost-weighted acquisition (measure it: docs/calibration.md).
  double relative_cost = 0.0;
  int initial_points = 0;  // cheap start points; 0 = 2 max(2d + 1, 5)

  bool enabled() const { return !experiments.empty(); }
};

struct JobSpec {
  std::string name, simulant;
  std::map<std::string, json> experiments;  // id -> base config
  std::vector<ParameterSpec> parameters;
  std::vector<HeldParameterSpec> held;      // "held_parameters"
  std::map<std::string, json> fixed;        // id -> {dotted key: value}
  std::map<std::string, json> fidelity;     // id -> {dotted key: value}
  std::vector<TargetSpec> targets;
  int budget = 30;  // DEM evaluations (every experiment run counts one)
  unsigned long seed = 1;
  int noise_seeds = 0;
  std::string noise_seed_key = "seed";
  // Points per iteration of the loop, evaluated concurrently (evaluate_batch). 0 (the default, no
  // "batch_size" in the job) = the threads the job runs on, i.e. the machine's cores unless the
  // caller limits them: the loop's points then depend on the machine, the results of each point
  // do not (the cache serves them to any machine).
  int batch_size = 0;
  // "probe_undetermined" (default true): where the misfit is within its threshold but the
  // surrogates leave a searched parameter undetermined (calibration.hpp, parameter_determined),
  // the loop probes along the least-known direction before it declares "converged" (bayes_loop.hpp,
  // step 5: up to 3 rounds of 2 points); false: the misfit within its threshold is enough.
  bool probe_undetermined = true;
  CheapFidelitySpec cheap_fidelity;  // "cheap_fidelity": {"relative_cost": 0.1, "experiments": {"repose": {...}}}
};

struct JobSpecOptions {
  // Base configs must name an experiment the engine knows (the CLI and service). Tests with
  // analytic evaluators turn this off; keys are then checked against the base config itself.
  bool require_known_experiments = true;
};

// `base_dir` resolves `config_file` paths (the job file's directory).
JobSpec parse_job_spec(const json& spec, const std::string& base_dir, const JobSpecOptions& options = {});
JobSpec load_job_spec(const std::string& path, const JobSpecOptions& options = {});

// The config of one experiment: base + fixed + fidelity (+ the cheap fidelity's overrides when
// `cheap`), then every parameter key set to `values` (one per parameter, in spec order; linear
// parameters usually at their reference).
json experiment_config(const JobSpec& spec, const std::string& experiment, const std::vector<double>& values, bool cheap = false);

// Ids of the experiments that have at least one target (only these are run).
std::vector<std::string> target_experiments(const JobSpec& spec);

// Indices (spec order) of the searched parameters: every parameter not solved in closed form.
std::vector<int> searched_parameters(const JobSpec& spec);

// Looks up a dotted path in a result; null when absent.
const json* find_result_field(const json& result, const std::string& dotted);
// Every numeric leaf of a result as a dotted path (used to say which fields exist).
std::vector<std::string> numeric_result_fields(const json& result);

}  // namespace regocal
