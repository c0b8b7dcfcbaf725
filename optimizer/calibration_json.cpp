// to_json of a CalibrationResult: the result.json of `regocal calibrate` and the HTTP job result.
#include "optimizer/calibration.hpp"

#include <algorithm>
#include <cmath>

namespace regocal {

namespace {

// Whether the DEM check at the fitted optimum lands within the threshold, and the target furthest
// off. The loop's "converged" means its best DEM point was within the threshold and the surrogates
// confident there; the check runs the DEM again at the optimum Ceres moved to on the surrogates, so
// with noisy read-outs the two can disagree, and the user must see which one holds.
json check_verdict(const CalibrationResult& r) {
  json c = {{"within_threshold", std::isfinite(r.misfit) && r.misfit <= r.misfit_threshold},
            {"misfit", r.misfit},
            {"threshold", r.misfit_threshold}};
  double best = INFINITY;
  for (double m : r.misfit_history) best = std::min(best, m);
  c["best_loop_misfit"] = std::isfinite(best) ? json(best) : json(nullptr);
  const TargetResidual* worst = nullptr;
  for (const auto& t : r.residuals)
    if (!worst || std::abs(t.residual) > std::abs(worst->residual)) worst = &t;
  if (worst) c["largest_residual"] = {{"target", worst->name}, {"normalised_residual", worst->residual}};
  return c;
}

}  // namespace

json to_json(const CalibrationResult& r) {
  json j;
  j["name"] = r.name;
  j["simulant"] = r.simulant;
  j["parameters"] = json::object();
  for (const auto& p : r.parameters) {
    json e = {{"value", p.value}, {"stderr", p.stderr_}, {"unit", p.unit}, {"bounds", {p.lower, p.upper}},
              {"solve", p.linear ? "linear" : "search"}};
    if (p.linear) e["clipped_to_bounds"] = p.clipped;
    else e["at_bound"] = p.at_bound, e["at_trust_bound"] = p.at_trust_bound;
    e["determined"] = p.determined;
    if (!p.would_determine.empty()) e["would_determine"] = p.would_determine;
    j["parameters"][p.name] = e;
  }
  j["held_parameters"] = r.held_parameters;
  j["evaluations_simulated"] = r.evaluations_simulated;
  j["evaluations_cached"] = r.evaluations_cached;
  j["evaluations_failed"] = r.evaluations_failed;
  j["failures"] = r.failures;
  j["batch_size"] = r.batch_size;
  j["noise_source"] = r.noise_source;
  j["probe_points"] = r.probe_points;
  if (!r.fidelities.is_null()) j["fidelities"] = r.fidelities;
  j["misfit"] = r.misfit;
  j["misfit_surrogate"] = r.surrogate_misfit;
  j["misfit_threshold"] = r.misfit_threshold;
  j["misfit_note"] = "chi^2 = sum(((simulated - measured)/sigma)^2) at the check evaluation; the threshold is its expectation "
                     "at the true parameters, sum over targets of (1 + noise_sd^2/sigma^2), a target profiled by a linear parameter "
                     "counting (n - 1)/n of that (n = targets of that parameter)";
  j["residuals"] = json::object();
  for (const auto& t : r.residuals) {
    j["residuals"][t.name] = {{"experiment", t.experiment}, {"field", t.field}, {"unit", t.unit}, {"measured", t.measured},
                              {"sigma", t.sigma}, {"noise_sd", t.noise_sd}, {"simulated", t.simulated}, {"surrogate", t.surrogate},
                              {"surrogate_sd", t.surrogate_sd}, {"normalised_residual", t.residual}};
  }
  j["stop_reason"] = r.stop_reason;
  json undetermined = json::array();
  for (const auto& p : r.parameters)
    if (!p.determined) undetermined.push_back(p.name);
  j["undetermined_parameters"] = undetermined;
  j["determined_note"] = "a parameter is determined when its stderr is at most 15 % of its search range (log range for a log-scale "
                         "parameter) or, solved in closed form, 20 % of its value; each undetermined parameter's would_determine says what "
                         "precision its main target would need, and the ridge report names a target that would break a trade-off";
  j["check"] = check_verdict(r);
  json corr = json::array();
  for (Eigen::Index i = 0; i < r.correlations.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index k = 0; k < r.correlations.cols(); ++k) row.push_back(r.correlations(i, k));
    corr.push_back(row);
  }
  j["correlations"] = {{"parameters", r.correlation_names}, {"matrix", corr}, {"covariance_note", r.covariance_note}};
  if (r.ridge.present) {
    json dir = json::object();
    for (size_t k = 0; k < r.correlation_names.size() && k < r.ridge.direction.size(); ++k) dir[r.correlation_names[k]] = r.ridge.direction[k];
    j["ridge"] = {{"parameters", r.ridge.parameters}, {"direction", dir},
                  {"direction_note", "unit vector in parameter coordinates scaled by each search range"},
                  {"condition_number", std::isfinite(r.ridge.condition_number) ? json(r.ridge.condition_number) : json("inf")},
                  {"max_abs_correlation", r.ridge.max_abs_correlation}, {"breaker", r.ridge.breaker}};
  } else {
    j["ridge"] = nullptr;
  }
  j["check_evaluation"] = r.check_evaluation;
  if (!r.check_failure.empty()) j["check_failure"] = r.check_failure;
  j["fidelity"] = r.fidelity;
  j["misfit_history"] = r.misfit_history;
  return j;
}

}  // namespace regocal
