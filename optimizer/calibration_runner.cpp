#include "optimizer/calibration_runner.hpp"

#include <algorithm>
#include <stdexcept>

namespace regocal::detail {

namespace {

// A noise replicate runs the job's seed key at base + stride * offset: a large prime, so replicate
// seeds of neighbouring job seeds never coincide.
constexpr long kNoiseSeedStride = 1000003L;

}  // namespace

Runner::Runner(const JobSpec& spec, Evaluator& ev, const CalibrationOptions& options)
    : spec_(spec), ev_(ev), options_(options), experiments_(target_experiments(spec)), start_(std::chrono::steady_clock::now()) {
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    if (!spec.parameters[i].linear) searched.push_back(static_cast<int>(i));
  }
  context_.threads = options.threads;
  context_.cancel = options.cancel;
}

std::vector<double> Runner::values_at(const Eigen::VectorXd& u) const {
  std::vector<double> v(spec_.parameters.size());
  for (size_t i = 0; i < spec_.parameters.size(); ++i) v[i] = spec_.parameters[i].reference;
  for (size_t k = 0; k < searched.size(); ++k) {
    const auto i = static_cast<size_t>(searched[k]);
    v[i] = from_unit(spec_.parameters[i], u(static_cast<Eigen::Index>(k)));
  }
  return v;
}

std::vector<json> Runner::configs_at(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& seed_offsets) const {
  std::vector<json> configs;
  for (size_t p = 0; p < points.size(); ++p) {
    auto values = values_at(points[p]);
    for (const auto& id : experiments_) {
      json c = experiment_config(spec_, id, values);
      if (seed_offsets[p] != 0) {
        const json* s = find_result_field(c, spec_.noise_seed_key);
        long base = s && s->is_number_integer() ? s->get<long>() : 0;
        apply_override(c, spec_.noise_seed_key, json(base + kNoiseSeedStride * seed_offsets[p]));
      }
      configs.push_back(std::move(c));
    }
  }
  return configs;
}

std::vector<Evaluation> Runner::evaluate_new(const std::vector<json>& configs) {
  // A config already run (the check point can coincide with a loop point) is not requested again.
  std::vector<json> fresh;
  std::vector<std::string> dumps;
  for (const auto& c : configs) {
    dumps.push_back(c.dump());
    if (!memo_.count(dumps.back()) && std::find(fresh.begin(), fresh.end(), c) == fresh.end()) fresh.push_back(c);
  }
  std::vector<Evaluation> fresh_evals = fresh.empty() ? std::vector<Evaluation>{} : ev_.evaluate_batch(fresh, context_);
  if (fresh_evals.size() != fresh.size()) {
    throw std::runtime_error("evaluator returned " + std::to_string(fresh_evals.size()) + " results for " + std::to_string(fresh.size()) +
                             " configs");
  }
  for (size_t i = 0; i < fresh.size(); ++i) {
    ++requested;
    if (fresh_evals[i].cached) ++cached;
    else ++simulated;
    memo_[fresh[i].dump()] = fresh_evals[i];
  }
  std::vector<Evaluation> evals;
  for (const auto& dmp : dumps) evals.push_back(memo_.at(dmp));
  return evals;
}

Eigen::VectorXd Runner::target_outputs(const std::map<std::string, const json*>& by_experiment) const {
  Eigen::VectorXd y(static_cast<Eigen::Index>(spec_.targets.size()));
  for (size_t j = 0; j < spec_.targets.size(); ++j) {
    const auto& t = spec_.targets[j];
    const json* v = find_result_field(*by_experiment.at(t.experiment), t.field);
    if (!v || !v->is_number()) {
      std::string fields;
      for (const auto& f : numeric_result_fields(*by_experiment.at(t.experiment))) fields += (fields.empty() ? "" : ", ") + f;
      throw ConfigError("targets[" + std::to_string(j) + "].field",
                        "result of experiment '" + t.experiment + "' has no numeric field '" + t.field + "'; numeric fields are: " + fields);
    }
    y(static_cast<Eigen::Index>(j)) = v->get<double>();
  }
  return y;
}

std::vector<Eigen::VectorXd> Runner::run(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& seed_offsets,
                                         const std::string& stage, std::map<std::string, json>* raw) {
  const std::vector<Evaluation> evals = evaluate_new(configs_at(points, seed_offsets));
  std::vector<Eigen::VectorXd> out;
  for (size_t p = 0; p < points.size(); ++p) {
    std::map<std::string, const json*> by_experiment;
    for (size_t e = 0; e < experiments_.size(); ++e) {
      const Evaluation& ev = evals[p * experiments_.size() + e];
      by_experiment[experiments_[e]] = &ev.result;
      if (seed_offsets[p] == 0) results[experiments_[e]].push_back({points[p], ev.result});
      if (raw) (*raw)[experiments_[e]] = json{{"result", ev.result}, {"cached", ev.cached}, {"key", ev.key}};
    }
    Eigen::VectorXd y = target_outputs(by_experiment);
    if (misfit_fn && seed_offsets[p] == 0) best_misfit = std::min(best_misfit, misfit_fn(y));
    out.push_back(y);
  }
  report(stage);
  return out;
}

void Runner::report(const std::string& stage) {
  if (!options_.progress) return;
  CalibrationProgress pr;
  pr.evaluations = requested;
  pr.budget = spec_.budget;
  pr.cached = cached;
  pr.best_misfit = best_misfit;
  double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  pr.seconds_left = requested > 0 ? elapsed / requested * std::max(0, spec_.budget - requested) : -1.0;
  pr.stage = stage;
  options_.progress(pr);
}

}  // namespace regocal::detail
