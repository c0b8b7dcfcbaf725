#include "optimizer/baselines.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "optimizer/calibration_misfit.hpp"
#include "optimizer/calibration_runner.hpp"
#include "optimizer/design.hpp"
#include "optimizer/loop_search.hpp"
#include "optimizer/nlopt_search.hpp"

namespace regocal {

namespace {

using detail::Misfit;
using detail::Runner;

// One baseline's DEM runs and bookkeeping: the misfit of every point it asks for, its best point
// and when it first reached the threshold.
struct BaselineRun {
  CalibrationOptions options;
  Runner runner;
  Misfit misfit;
  BaselineResult result;
  double threshold;
  // `what` names the method in the error for a job without searched parameters.
  BaselineRun(const JobSpec& spec, Evaluator& ev, int threads, double thr, const std::string& method, const std::string& what)
      : options(options_with_threads(threads)), runner(spec, ev, options), misfit(detail::build_misfit(spec)), threshold(thr) {
    result.method = method;
    if (runner.searched.empty()) throw ConfigError("parameters", "the " + what + " baseline needs at least one searched parameter");
  }
  int dimension() const { return static_cast<int>(runner.searched.size()); }
  double worst_so_far() const {
    double worst = 1.0;
    for (double m : result.misfit_history) worst = std::max(worst, m);
    return worst;
  }
  double at(const Eigen::VectorXd& u) {
    // A failed run goes on as the worst point so far, doubled: a finite value, since BOBYQA's
    // quadratic model cannot take an infinite one.
    const Observation obs = runner.run({u}, {0}, "baseline")[0];
    double f = obs.failure.empty() ? misfit(obs.y) : 2.0 * worst_so_far();
    result.misfit_history.push_back(f);
    result.evaluations = runner.requested;
    if (obs.failure.empty()) {
      points.push_back(u);
      outputs.push_back(obs.y);
      noise.push_back(obs.noise_variance.size() ? obs.noise_variance : Eigen::VectorXd::Constant(obs.y.size(), std::nan("")));
      result.point_misfit.push_back(f);
      result.evaluations_at.push_back(runner.requested);
    }
    if (result.misfit_history.size() == 1 || f < result.best_misfit) {
      result.best_misfit = f;
      result.best_values.clear();
      for (size_t k = 0; k < runner.searched.size(); ++k) result.best_values.push_back(u(static_cast<Eigen::Index>(k)));
    }
    if (result.evaluations_to_threshold < 0 && f <= threshold) result.evaluations_to_threshold = runner.requested;
    return f;
  }
  BaselineResult finish(const JobSpec& spec) {
    const auto m = static_cast<Eigen::Index>(spec.targets.size());
    result.points = detail::rows(points, dimension());
    result.outputs = detail::rows(outputs, m);
    result.noise_variance = detail::rows(noise, m);
    for (size_t k = 0; k < result.best_values.size(); ++k) {
      result.best_values[k] = from_unit(spec.parameters[static_cast<size_t>(runner.searched[k])], result.best_values[k]);
    }
    return result;
  }

 private:
  std::vector<Eigen::VectorXd> points, outputs, noise;
  static CalibrationOptions options_with_threads(int threads) {
    CalibrationOptions o;
    o.threads = threads;
    return o;
  }
};

}  // namespace

BaselineEstimate baseline_estimate(const JobSpec& spec, const BaselineResult& result, int points) {
  if (points < 2 || points > result.points.rows()) {
    throw std::invalid_argument("baseline_estimate: points must be in [2, " + std::to_string(result.points.rows()) + "], got " +
                                std::to_string(points));
  }
  const auto n = static_cast<Eigen::Index>(points);
  const auto first = result.point_misfit.begin();
  const auto best = static_cast<Eigen::Index>(std::min_element(first, first + points) - first);
  BaselineEstimate out;
  out.estimate = estimate_at(spec, result.points.topRows(n), result.outputs.topRows(n), result.noise_variance.topRows(n),
                             result.points.row(best).transpose());
  out.misfit = result.point_misfit[static_cast<size_t>(best)];
  out.evaluations = result.evaluations_at[static_cast<size_t>(points - 1)];
  return out;
}

BaselineResult run_direct_bobyqa(const JobSpec& spec, Evaluator& evaluator, int max_evaluations, double threshold, int threads) {
  BaselineRun run(spec, evaluator, threads, threshold, "bobyqa", "BOBYQA");
  const int d = run.dimension();
  const int per_point = static_cast<int>(target_experiments(spec).size());
  NloptSearch search = unit_box_search(nlopt::LN_BOBYQA, static_cast<size_t>(d));
  search.initial_step = 0.25;
  search.max_evaluations = std::max(1, max_evaluations / std::max(1, per_point));
  search.xtol_abs = 1e-6;
  if (std::isfinite(threshold)) search.stop_value = threshold;
  // A DEM run that fails inside the objective stops the baseline with its error.
  search.early_stop = NloptEarlyStop::roundoff_or_forced;
  const NloptObjective objective = [&run](const std::vector<double>& x, std::vector<double>&) {
    return run.at(Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(x.size())));
  };
  std::vector<double> x(static_cast<size_t>(d), 0.5);
  run_nlopt(search, objective, x);
  return run.finish(spec);
}

BaselineResult run_lhs_best_of_n(const JobSpec& spec, Evaluator& evaluator, int n, double threshold, int threads) {
  BaselineRun run(spec, evaluator, threads, threshold, "lhs", "Latin-hypercube");
  Eigen::MatrixXd design = latin_hypercube(std::max(1, n), run.dimension(), spec.seed);
  for (Eigen::Index i = 0; i < design.rows(); ++i) run.at(design.row(i).transpose());
  return run.finish(spec);
}

}  // namespace regocal
