#pragma once
// The one seam through which every DEM run in the product passes. The CLI, the HTTP service, the
// calibration loop and the diagnosis hold an Evaluator and never run the engine directly; the run
// cache (db/CachedEvaluator), a test double or a remote backend plug in here and nowhere else.
#include <functional>
#include <vector>

#include "engine/experiments/experiment.hpp"

namespace regocal {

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

// Runs the experiment in-process with the embedded engine (run_with_blow_up_retries).
// A config with "replicates" runs each seed (engine/evaluator/replicates.hpp); a batch runs side by
// side on the cores (engine/evaluator/concurrency.hpp), each run's files in a subdirectory of
// context.output_dir (seed<N> for replicates).
class EngineEvaluator final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext& context) override;
  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override;
};

// The canonical form of any config the seam accepts: canonical_form() of the experiment, or of
// its base config plus the sorted seed set for a replicate config.
json canonical_run_form(const json& config);

}  // namespace regocal
