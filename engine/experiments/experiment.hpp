#pragma once
// An experiment is a virtual lab test: it turns a config into a result. Each one supplies two free
// functions: `resolve` validates a config and returns its canonical form (every default filled in,
// so two configs that mean the same run have the same form), and `run` performs the simulation.
// Engine-internal: db/ and optimizer/ reach experiments only through the seam it implements
// (engine/evaluator/evaluator.hpp: RunContext, Progress, canonical_form; docs/architecture.md).
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"
#include "engine/core/errors.hpp"
#include "engine/evaluator/evaluator.hpp"

namespace regocal {

struct Experiment {
  std::string name;
  std::string description;
  json (*resolve)(const json& config);
  json (*run)(const json& resolved_config, const RunContext& context);
};

// The `resolve` of an experiment whose `read(config, resolved*)` validates a config and records the
// canonical form as it goes (FieldReader does the recording): one definition for all experiments.
template <auto Read>
json resolve_by_reading(const json& config) {
  json resolved = json::object();
  Read(config, &resolved);
  return resolved;
}

// All experiments the engine knows ("box_settle", "repose", "pin_on_disc", ...).
const std::vector<Experiment>& experiments();
// Throws ConfigError on field "experiment" when the name is unknown.
const Experiment& find_experiment(const std::string& name);

// Runs a config (canonicalising it first) and returns result.json's content. Every result carries
// engine_version, experiment, particles, steps, simulated_s, wall_s and threads.
json run_experiment(const json& config, const RunContext& context);

}  // namespace regocal
