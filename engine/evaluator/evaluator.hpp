#pragma once
// The one seam through which every DEM run in the product passes. The CLI, the HTTP service, the
// calibration loop and the diagnosis hold an Evaluator and never run the engine directly; the run
// cache (db/CachedEvaluator), a test double or a remote backend plug in here and nowhere else.
//
// Part of the engine API (target regocal_engine_api, with engine/config/config_reader.hpp,
// engine/core/errors.hpp, engine/core/vec3.hpp and engine/io/svg_plot.hpp): the only engine headers
// db/ and optimizer/ may include, and they include no other engine header (docs/architecture.md).
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"
#include "engine/core/errors.hpp"

namespace regocal {

struct Progress {
  std::string stage;      // "fill", "settle", "lift", "rest", "slide", ...
  double fraction = 0.0;  // of the whole run, 0..1
  std::string message;    // one human line (time, kinetic energy, contacts, max overlap)
};

struct RunContext {
  int threads = 0;             // 0 = all cores
  std::string output_dir;      // empty = write no files, only return the result
  std::function<void(const Progress&)> progress;  // may be empty
  const std::atomic<bool>* cancel = nullptr;      // checked at every step of every stage
};

// The canonical form of any experiment config: the experiment's resolved config (every default
// filled in, pair names sorted) plus "experiment" and "engine_version". Everything that determines
// a run's result is in it; nothing else is (not the thread count: results do not depend on it, see
// docs/engine.md; not output paths). The run cache keys on it (db/CachedEvaluator). Throws
// ConfigError naming the field for a bad config, on field "experiment" for an unknown experiment.
// A config with "engine": "liggghts" adds the backend and its version (engine/liggghts/).
json canonical_form(const json& config);

struct Evaluation {
  json result;          // result.json content
  bool cached = false;  // served without simulating
  std::string key;      // cache key when the evaluator has one
};

class Evaluator {
 public:
  virtual ~Evaluator() = default;
  // `config` is a complete experiment config; errors in it throw ConfigError.
  virtual Evaluation evaluate(const json& config, const RunContext& context) = 0;
  // Runs several evaluations; the default runs them one after the other, each with all threads.
  virtual std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context);
};

// Runs `run` on `config`; after a numerical blow-up (BlowUpError) it runs again with half the
// time step fraction (time.step_fraction, default 0.2), at most `retries` times: 8 of 356 pin
// slices of the LHS-1/LMS-1 diagnoses blew up (mostly a grain shot off the pin's trailing edge at
// 50 m/s; docs/engine.md, Safety) and one such run used to end a diagnosis of hours. The result records every retry
// (`blow_up_retries`: [{step_fraction, message}]) and `time_step_fraction_used`; the cache keeps
// it under the requested config. A run that still blows up throws with every message; other
// errors (a cancelled run, a bad config) pass through untouched.
using ExperimentRunner = std::function<json(const json& config, const RunContext& context)>;
json run_with_blow_up_retries(const json& config, const RunContext& context, const ExperimentRunner& run, int retries = 2);

// Runs the experiment in-process with the embedded engine (run_with_blow_up_retries). Declared
// here so that whoever assembles the product (service/, the tests) can create it; db/ and
// optimizer/ only ever hold an Evaluator&.
// A config with "replicates" runs each seed (engine/evaluator/replicates.hpp); a batch runs side by
// side on the cores (engine/evaluator/concurrency.hpp), each run's files in a subdirectory of
// context.output_dir (seed<N> for replicates). A config with "engine": "liggghts" is handed to the
// LIGGGHTS backend (LiggghtsEvaluator, engine/liggghts/liggghts_evaluator.hpp), so every caller of
// this evaluator (CLI, service, run cache, MPI farm workers) runs it without knowing which engine does.
class EngineEvaluator final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext& context) override;
  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override;
};

// The canonical form of any config the seam accepts: canonical_form() of the experiment, or of
// its base config plus the sorted seed set for a replicate config.
json canonical_run_form(const json& config);

}  // namespace regocal
