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

namespace {

// The backend fields of a config ("engine", "liggghts"; engine/liggghts/liggghts_evaluator.hpp),
// checked. "engine": "regocal" is the default and is dropped, so it keys the same run as no field.
json without_default_engine(const json& config) {
  json c = config;
  auto engine = c.find("engine");
  if (engine != c.end()) {
    if (!engine->is_string() || (*engine != "regocal" && *engine != "liggghts")) {
      throw ConfigError("engine", "must be one of 'regocal' (the embedded engine, the default), 'liggghts'");
    }
    if (*engine == "liggghts") {
      throw ConfigError("engine", "the embedded engine does not run a \"liggghts\" config: it goes through "
                                  "LiggghtsEvaluator (engine/liggghts/), which EngineEvaluator hands it to");
    }
    c.erase("engine");
  }
  if (c.contains("liggghts")) throw ConfigError("liggghts", "goes only with \"engine\": \"liggghts\"");
  return c;
}

}  // namespace

json canonical_experiment_form(const json& config) {
  if (!config.is_object()) throw ConfigError("", "config must be a JSON object");
  auto it = config.find("experiment");
  if (it == config.end() || !it->is_string()) throw ConfigError("experiment", "is required (a string)");
  json resolved = find_experiment(it->get<std::string>()).resolve(without_default_engine(config));
  resolved["experiment"] = it->get<std::string>();
  resolved["engine_version"] = kEngineVersion;
  return resolved;
}

RunCost estimate_run_cost(const json& config) {
  json c = config;
  // A canonical form may come in (its version is not a config field); a LIGGGHTS run costs the
  // same particle-steps as the embedded engine's of the same experiment fields.
  for (const char* backend_field : {"engine_version", "engine", "liggghts"}) c.erase(backend_field);
  json resolved = canonical_experiment_form(c);
  resolved.erase("engine_version");
  return find_experiment(resolved["experiment"].get<std::string>()).cost(resolved);
}

json run_experiment(const json& config, const RunContext& context) {
  json resolved = canonical_experiment_form(config);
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
