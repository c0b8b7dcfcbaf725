#include "engine/evaluator/evaluator.hpp"

#include "engine/evaluator/concurrency.hpp"
#include "engine/evaluator/replicates.hpp"
#include "engine/experiments/experiment.hpp"
#include "engine/liggghts/liggghts_evaluator.hpp"
#include "engine/system/simulation_setup.hpp"

namespace regocal {

json canonical_form(const json& config) {
  if (names_liggghts(config)) return liggghts_canonical_form(config);
  return canonical_experiment_form(config);
}

std::vector<Evaluation> Evaluator::evaluate_batch(const std::vector<json>& configs, const RunContext& context) {
  std::vector<Evaluation> out;
  out.reserve(configs.size());
  for (const auto& c : configs) out.push_back(evaluate(c, context));
  return out;
}

json run_with_blow_up_retries(const json& config, const RunContext& context, const ExperimentRunner& run, int retries) {
  json c = config;
  json record = json::array();
  std::string messages;
  for (int attempt = 0;; ++attempt) {
    const bool given = c.contains("time") && c["time"].is_object() && c["time"].contains("step_fraction") && c["time"]["step_fraction"].is_number();
    const double fraction = given ? c["time"]["step_fraction"].get<double>() : kDefaultStepFraction;
    try {
      json result = run(c, context);
      if (!record.empty()) {
        result["blow_up_retries"] = record;
        result["time_step_fraction_used"] = fraction;
      }
      return result;
    } catch (const BlowUpError& e) {
      if (context.cancel && context.cancel->load()) throw;
      messages += (messages.empty() ? "" : "; ") + std::string("at time.step_fraction ") + std::to_string(fraction) + ": " + e.what();
      if (attempt >= retries) {
        throw BlowUpError("blew up " + std::to_string(attempt + 1) + " times, the time step halved after each: " + messages);
      }
      record.push_back({{"step_fraction", fraction}, {"message", e.what()}});
      apply_override(c, "time.step_fraction", json(0.5 * fraction));
    }
  }
}

Evaluation EngineEvaluator::evaluate(const json& config, const RunContext& context) {
  if (has_replicates(config)) return evaluate_batch({config}, context).front();
  if (names_liggghts(config)) return LiggghtsEvaluator().evaluate(config, context);
  Evaluation e;
  e.result = run_with_blow_up_retries(config, context, [](const json& c, const RunContext& ctx) { return run_experiment(c, ctx); });
  return e;
}

}  // namespace regocal

namespace regocal {

json canonical_run_form(const json& config) {
  if (!has_replicates(config)) return canonical_form(config);
  return canonical_replicate_form(config, [](const json& c) { return canonical_form(c); });
}

std::vector<Evaluation> EngineEvaluator::evaluate_batch(const std::vector<json>& configs, const RunContext& context) {
  return evaluate_with_replicates(configs, context, [this](const std::vector<json>& singles, const RunContext& c) {
    return evaluate_side_by_side(singles, c, [this](const json& config, const RunContext& mine) { return evaluate(config, mine); });
  });
}

}  // namespace regocal
