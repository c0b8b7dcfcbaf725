#include "optimizer/calibration_runner.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace regocal::detail {

namespace {

// A noise replicate runs the job's seed key at base + stride * offset: a large prime, so replicate
// seeds of neighbouring job seeds never coincide.
constexpr long kNoiseSeedStride = 1000003L;

// The DEM runs one config stands for: its replicate seeds (engine/evaluator/replicates.hpp), or 1.
int dem_runs_of(const json& config) {
  if (!config.contains("replicates") || !config.at("replicates").is_object()) return 1;
  const json& r = config.at("replicates");
  if (r.contains("seeds") && r.at("seeds").is_array()) return std::max<int>(1, static_cast<int>(r.at("seeds").size()));
  if (r.contains("count") && r.at("count").is_number_integer()) return std::max(1, r.at("count").get<int>());
  return 1;
}

// Noise variance of a replicate result's field: the variance of the mean of S seeds, seed_sd^2 / S
// (engine/evaluator/replicates.hpp); NaN for a single-seed result.
double replicate_noise_variance(const json& result, const std::string& field) {
  const json* count = find_result_field(result, "replicates.count");
  const json* sd = result.contains("seed_sd") ? find_result_field(result.at("seed_sd"), field) : nullptr;
  if (!count || !count->is_number() || !sd || !sd->is_number() || count->get<double>() < 2) return std::nan("");
  return sd->get<double>() * sd->get<double>() / count->get<double>();
}

}  // namespace

Runner::Runner(const JobSpec& spec, Evaluator& ev, const CalibrationOptions& options)
    : spec_(spec), ev_(ev), options_(options), experiments_(target_experiments(spec)), start_(std::chrono::steady_clock::now()) {
  searched = searched_parameters(spec);
  context_.threads = options.threads;
  context_.cancel = options.cancel;
  for (const auto& id : experiments_) {
    if (spec.cheap_fidelity.experiments.count(id)) cheap_experiments_.push_back(id);
  }
  if (!cheap_experiments_.empty()) {
    cheap_run_cost_ = spec.cheap_fidelity.relative_cost * static_cast<double>(experiments_.size()) / static_cast<double>(cheap_experiments_.size());
  }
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

std::vector<Runner::PlannedRun> Runner::plan(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& seed_offsets,
                                             const std::vector<Fidelity>* fidelities) const {
  std::vector<PlannedRun> runs;
  for (size_t p = 0; p < points.size(); ++p) {
    const auto values = values_at(points[p]);
    const bool cheap = fidelities && (*fidelities)[p] == Fidelity::cheap;
    for (const auto& id : cheap ? cheap_experiments_ : experiments_) {
      json c = experiment_config(spec_, id, values, cheap);
      if (seed_offsets[p] != 0) {
        const json* s = find_result_field(c, spec_.noise_seed_key);
        long base = s && s->is_number_integer() ? s->get<long>() : 0;
        apply_override(c, spec_.noise_seed_key, json(base + kNoiseSeedStride * seed_offsets[p]));
      }
      runs.push_back(PlannedRun{p, id, cheap, std::move(c)});
    }
  }
  return runs;
}

std::vector<Evaluation> Runner::evaluate_one_by_one(const std::vector<json>& configs) {
  std::vector<Evaluation> evals;
  for (const auto& c : configs) {
    try {
      evals.push_back(ev_.evaluate(c, context_));
    } catch (const SimulationError& e) {
      if (options_.cancel && options_.cancel->load()) throw;
      evals.push_back(Evaluation{});
      failure_of_[c.dump()] = e.what();
    }
  }
  return evals;
}

std::vector<Evaluation> Runner::evaluate_new(const std::vector<PlannedRun>& runs, const std::string& stage) {
  // A config already run (the check point can coincide with a loop point) is not requested again.
  std::vector<json> fresh;
  std::vector<double> fresh_cost;
  std::vector<std::string> dumps;
  for (const auto& r : runs) {
    dumps.push_back(r.config.dump());
    if (!memo_.count(dumps.back()) && std::find(fresh.begin(), fresh.end(), r.config) == fresh.end()) {
      fresh.push_back(r.config);
      fresh_cost.push_back(r.cheap ? cheap_run_cost_ : 1.0);
    }
  }
  in_flight_ = 0;
  for (const auto& c : fresh) in_flight_ += dem_runs_of(c);
  if (!fresh.empty()) report(stage);
  std::vector<Evaluation> fresh_evals;
  try {
    if (!fresh.empty()) fresh_evals = ev_.evaluate_batch(fresh, context_);
  } catch (const SimulationError&) {
    // One run of the batch failed and took the batch's results with it. The runs that finished
    // are in the run cache when there is one; run each config again on its own.
    if (options_.cancel && options_.cancel->load()) throw;
    fresh_evals = evaluate_one_by_one(fresh);
  }
  in_flight_ = 0;
  if (fresh_evals.size() != fresh.size()) {
    throw std::runtime_error("evaluator returned " + std::to_string(fresh_evals.size()) + " results for " + std::to_string(fresh.size()) +
                             " configs");
  }
  for (size_t i = 0; i < fresh.size(); ++i) {
    ++requested;
    cost += fresh_cost[i];
    if (failure_of_.count(fresh[i].dump())) {
      ++failed;
    } else if (fresh_evals[i].cached) {
      ++cached;
    } else {
      ++simulated;
    }
    memo_[fresh[i].dump()] = fresh_evals[i];
  }
  std::vector<Evaluation> evals;
  for (const auto& dmp : dumps) evals.push_back(memo_.at(dmp));
  return evals;
}

Observation Runner::target_outputs(const std::map<std::string, const json*>& by_experiment) const {
  Observation obs;
  Eigen::VectorXd& y = obs.y;
  y.resize(static_cast<Eigen::Index>(spec_.targets.size()));
  obs.noise_variance.resize(y.size());
  for (size_t j = 0; j < spec_.targets.size(); ++j) {
    const auto& t = spec_.targets[j];
    auto found = by_experiment.find(t.experiment);
    if (found == by_experiment.end()) {
      // A cheap point: this target's experiment has no cheap fidelity.
      y(static_cast<Eigen::Index>(j)) = obs.noise_variance(static_cast<Eigen::Index>(j)) = std::nan("");
      continue;
    }
    const json* v = find_result_field(*found->second, t.field);
    if (!v || !v->is_number()) {
      std::string fields;
      for (const auto& f : numeric_result_fields(*by_experiment.at(t.experiment))) fields += (fields.empty() ? "" : ", ") + f;
      throw ConfigError("targets[" + std::to_string(j) + "].field",
                        "result of experiment '" + t.experiment + "' has no numeric field '" + t.field + "'; numeric fields are: " + fields);
    }
    y(static_cast<Eigen::Index>(j)) = v->get<double>();
    // NaN where the experiment ran one seed: the loop pools what is known, the rest comes from
    // noise sites.
    obs.noise_variance(static_cast<Eigen::Index>(j)) = replicate_noise_variance(*by_experiment.at(t.experiment), t.field);
  }
  return obs;
}

void Runner::record_failure(const Eigen::VectorXd& u, int seed_offset, const std::string& experiment, const std::string& stage,
                            const std::string& message) {
  json values = json::object();
  const std::vector<double> v = values_at(u);
  for (size_t i = 0; i < spec_.parameters.size(); ++i) values[spec_.parameters[i].name] = v[i];
  failures.push_back(json{{"stage", stage}, {"experiment", experiment}, {"parameters", values}, {"seed_offset", seed_offset}, {"message", message}});
}

std::vector<Observation> Runner::run(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& seed_offsets,
                                     const std::string& stage, std::map<std::string, json>* raw, const std::vector<Fidelity>* fidelities) {
  const std::vector<PlannedRun> runs = plan(points, seed_offsets, fidelities);
  const std::vector<Evaluation> evals = evaluate_new(runs, stage);
  std::vector<std::map<std::string, const json*>> by_experiment(points.size());
  std::vector<std::string> failure(points.size());
  for (size_t i = 0; i < runs.size(); ++i) {
    const PlannedRun& r = runs[i];
    auto f = failure_of_.find(r.config.dump());
    if (f != failure_of_.end()) {
      failure[r.point] += (failure[r.point].empty() ? "" : "; ") + r.experiment + (r.cheap ? " (cheap fidelity)" : "") + ": " + f->second;
      if (reported_failures_.insert(f->first).second) record_failure(points[r.point], seed_offsets[r.point], r.experiment, stage, f->second);
      continue;
    }
    by_experiment[r.point][r.experiment] = &evals[i].result;
    // The ridge breaker reads the expensive fidelity's results only.
    if (seed_offsets[r.point] == 0 && !r.cheap) results[r.experiment].push_back({points[r.point], evals[i].result});
    if (raw) (*raw)[r.experiment] = json{{"result", evals[i].result}, {"cached", evals[i].cached}, {"key", evals[i].key}};
  }
  std::vector<Observation> out;
  for (size_t p = 0; p < points.size(); ++p) {
    const bool cheap = fidelities && (*fidelities)[p] == Fidelity::cheap;
    if (!failure[p].empty()) {
      Observation failed_point;
      failed_point.failure = failure[p];
      out.push_back(std::move(failed_point));
      continue;
    }
    Observation obs = target_outputs(by_experiment[p]);
    if (misfit_fn && seed_offsets[p] == 0 && !cheap) best_misfit = std::min(best_misfit, misfit_fn(obs.y));
    out.push_back(std::move(obs));
  }
  report(stage);
  return out;
}

void Runner::report(const std::string& stage) {
  if (!options_.progress) return;
  CalibrationProgress pr;
  pr.evaluations = static_cast<int>(std::lround(cost));
  pr.budget = spec_.budget;
  pr.cached = cached;
  pr.failed = failed;
  pr.in_flight = in_flight_;
  pr.best_misfit = best_misfit;
  double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  pr.seconds_left = cost > 0 ? elapsed / cost * std::max(0.0, spec_.budget - cost) : -1.0;
  pr.stage = stage;
  options_.progress(pr);
}

}  // namespace regocal::detail
