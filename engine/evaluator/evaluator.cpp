#include "engine/evaluator/evaluator.hpp"

namespace regocal {

std::vector<Evaluation> Evaluator::evaluate_batch(const std::vector<json>& configs, const RunContext& context) {
  std::vector<Evaluation> out;
  out.reserve(configs.size());
  for (const auto& c : configs) out.push_back(evaluate(c, context));
  return out;
}

Evaluation EngineEvaluator::evaluate(const json& config, const RunContext& context) {
  Evaluation e;
  e.result = run_experiment(config, context);
  return e;
}

}  // namespace regocal
