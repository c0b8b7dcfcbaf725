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

// What a run will cost, known from its config alone (no particles inserted, no mesh built), so a
// service can refuse work that cannot finish before starting it. The work of a run grows as
// particles x steps; the steps are bounded by the stage caps over the (Rayleigh) time step.
struct RunCost {
  long particles = 0;           // as the setup will insert them (derived from the geometry where it is)
  std::string particles_field;  // the field that sets the count ("particles.count", "cell.layer_thickness_diameters")
  double time_step_s = 0;       // time.step_fraction x the Rayleigh step of the smallest grain
  double max_simulated_s = 0;   // upper bound: every stage at its cap (a sliding stage: distance / speed)
  std::string longest_stage_field;  // the cap that contributes most ("settle.max_time_s", "slide.distance_m")
  double max_steps() const { return time_step_s > 0 ? max_simulated_s / time_step_s : 0.0; }
  double particle_steps() const { return static_cast<double>(particles) * max_steps(); }
};

struct Experiment {
  std::string name;
  std::string description;
  json (*resolve)(const json& config);
  json (*run)(const json& resolved_config, const RunContext& context);
  RunCost (*cost)(const json& resolved_config);
};

// The `resolve` of an experiment whose `read(config, resolved*)` validates a config and records the
// canonical form as it goes (FieldReader does the recording): one definition for all experiments.
template <auto Read>
json resolve_by_reading(const json& config) {
  json resolved = json::object();
  Read(config, &resolved);
  return resolved;
}

// The canonical form of a config the embedded engine runs (canonical_form of evaluator.hpp for
// every config without "engine": "liggghts"): the experiment's resolved config plus "experiment"
// and "engine_version"; "engine": "regocal" (the default) is dropped. ConfigError naming the field.
json canonical_experiment_form(const json& config);

// All experiments the engine knows ("box_settle", "repose", "pin_on_disc", ...).
const std::vector<Experiment>& experiments();
// Throws ConfigError on field "experiment" when the name is unknown.
const Experiment& find_experiment(const std::string& name);

// The cost of one run of a (single, non-replicate) config or of its canonical form, canonicalising
// it first; ConfigError as
// canonical_form for a bad config. Reads the config as the run will, without running the setup.
RunCost estimate_run_cost(const json& config);

// Runs a config with the embedded engine (canonicalising it first) and returns result.json's content. Every result carries
// engine_version, experiment, particles, steps, simulated_s, wall_s and threads.
json run_experiment(const json& config, const RunContext& context);

}  // namespace regocal
