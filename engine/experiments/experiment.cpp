#include "engine/experiments/experiment.hpp"

#include <chrono>
#include <omp.h>

#include "engine/core/version.hpp"

namespace regocal {

// Each experiment's translation unit defines its descriptor; the list is spelled out here (not
// self-registered through static initialisers) so the set is visible in one place.
const Experiment& box_settle_experiment();
const Experiment& pin_on_disc_experiment();
const Experiment& repose_experiment();

const std::vector<Experiment>& experiments() {
  static const std::vector<Experiment> all = {box_settle_experiment(), pin_on_disc_experiment(), repose_experiment()};
  return all;
}

const Experiment& find_experiment(const std::string& name) {
  std::string names;
  for (const auto& e : experiments()) {
    if (e.name == name) return e;
    names += (names.empty() ? "'" : ", '") + e.name + "'";
  }
  throw ConfigError("experiment", "unknown experiment '" + name + "'; must be one of " + names);
}

json canonical_form(const json& config) {
  if (!config.is_object()) throw ConfigError("", "config must be a JSON object");
  auto it = config.find("experiment");
  if (it == config.end() || !it->is_string()) throw ConfigError("experiment", "is required (a string)");
  json resolved = find_experiment(it->get<std::string>()).resolve(config);
  resolved["experiment"] = it->get<std::string>();
  resolved["engine_version"] = kEngineVersion;
  return resolved;
}

RunCost estimate_run_cost(const json& config) {
  json c = config;
  c.erase("engine_version");  // a canonical form may come in: its version is not a config field
  json resolved = canonical_form(c);
  resolved.erase("engine_version");
  return find_experiment(resolved["experiment"].get<std::string>()).cost(resolved);
}

json run_experiment(const json& config, const RunContext& context) {
  json resolved = canonical_form(config);
  const Experiment& e = find_experiment(resolved["experiment"].get<std::string>());
  RunContext ctx = context;
  if (ctx.threads <= 0) ctx.threads = omp_get_num_procs();
  auto t0 = std::chrono::steady_clock::now();
  resolved.erase("engine_version");  // added by canonical_form; not a field of the experiment
  json result = e.run(resolved, ctx);
  double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result["engine_version"] = kEngineVersion;
  result["experiment"] = e.name;
  result["wall_s"] = wall;
  result["threads"] = ctx.threads;
  return result;
}

}  // namespace regocal
