#pragma once
// The one seam through which every DEM run in the product passes. The CLI, the HTTP service, the
// calibration loop and the diagnosis hold an Evaluator and never run the engine directly; the run
// cache (db/CachedEvaluator), a test double or a remote backend plug in here and nowhere else.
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

// Runs the experiment in-process with the embedded engine.
class EngineEvaluator final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext& context) override;
};

}  // namespace regocal
