#include "optimizer/loop_search.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "optimizer/nlopt_search.hpp"

namespace regocal::detail {

namespace {

// Objective calls of the acquisition search per unit-box dimension, plus a base: DIRECT-L divides
// the box into hyper-rectangles and needs a few hundred calls per dimension to resolve a basin of
// ~0.1 of the box; the BOBYQA polish from its best point converges in a few dozen. The acquisition
// is a surrogate (no DEM run), so these cost milliseconds.
constexpr int kDirectEvaluationsPerDimension = 250, kDirectEvaluationsBase = 150;
constexpr int kBobyqaEvaluationsPerDimension = 60, kBobyqaEvaluationsBase = 40;

// Exploration (when EI offers nothing): this many random candidates per dimension, none closer
// than kExplorationMinDistance to a known point (a point that close teaches the GP nothing new).
constexpr int kExplorationCandidatesPerDimension = 500;
constexpr double kExplorationMinDistance = 1e-3;

}  // namespace

double misfit_of(const LoopProblem& problem, const Eigen::VectorXd& y) { return problem.misfit ? problem.misfit(y) : y(0); }

double distance_to(const std::vector<Eigen::VectorXd>& points, const Eigen::VectorXd& u) {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& p : points) d = std::min(d, (p - u).norm());
  return d;
}

Eigen::MatrixXd rows(const std::vector<Eigen::VectorXd>& v, Eigen::Index cols) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(v.size()), cols);
  for (size_t i = 0; i < v.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  return m;
}

double expected_improvement_at(const LoopProblem& problem, const Predictor& predict, const MonteCarloImprovement& mc, double best,
                               const Eigen::VectorXd& u) {
  Eigen::VectorXd mean, sd;
  predict(u, mean, sd);
  if (!problem.misfit) return expected_improvement(mean(0), sd(0), best);
  return mc.expected_improvement(mean, sd, best, problem.misfit);
}

std::pair<Eigen::VectorXd, double> maximise_expected_improvement(const LoopProblem& problem, const Predictor& predict,
                                                                 const MonteCarloImprovement& mc, double best,
                                                                 const Eigen::VectorXd& incumbent) {
  const int d = problem.dimension;
  const NloptObjective objective = [&](const std::vector<double>& u, std::vector<double>& grad) {
    if (!grad.empty()) std::fill(grad.begin(), grad.end(), 0.0);
    return expected_improvement_at(problem, predict, mc, best, Eigen::Map<const Eigen::VectorXd>(u.data(), static_cast<Eigen::Index>(u.size())));
  };
  std::vector<Eigen::VectorXd> starts;
  double best_value = -1.0;
  Eigen::VectorXd best_u = incumbent;
  {
    NloptSearch global = unit_box_search(nlopt::GN_DIRECT_L, static_cast<size_t>(d));
    global.maximise = true;
    global.max_evaluations = kDirectEvaluationsPerDimension * d + kDirectEvaluationsBase;
    std::vector<double> u(static_cast<size_t>(d), 0.5);
    run_nlopt(global, objective, u);  // an early stop leaves DIRECT's best point in u
    starts.push_back(Eigen::Map<Eigen::VectorXd>(u.data(), d));
  }
  starts.push_back(incumbent);
  NloptSearch local = unit_box_search(nlopt::LN_BOBYQA, static_cast<size_t>(d));
  local.maximise = true;
  local.max_evaluations = kBobyqaEvaluationsPerDimension * d + kBobyqaEvaluationsBase;
  local.xtol_abs = 1e-7;
  local.initial_step = 0.05;
  local.reevaluate_after_stop = true;
  for (const auto& s : starts) {
    std::vector<double> u(s.data(), s.data() + d);
    for (double& v : u) v = std::min(1.0, std::max(0.0, v));
    const double value = run_nlopt(local, objective, u).value;
    if (value > best_value) {
      best_value = value;
      best_u = Eigen::Map<Eigen::VectorXd>(u.data(), d);
    }
  }
  return {best_u, best_value};
}

Eigen::VectorXd pooled_variance(const std::vector<const std::vector<Eigen::VectorXd>*>& sets, const Eigen::VectorXd& given,
                                std::vector<bool>* contributed) {
  if (contributed) contributed->assign(sets.size(), false);
  Eigen::VectorXd floor = given;
  for (Eigen::Index i = 0; i < given.size(); ++i) {
    double sum = 0.0, count = 0.0;
    for (size_t k = 0; k < sets.size(); ++k) {
      for (const auto& v : *sets[k]) {
        if (!std::isfinite(v(i))) continue;
        sum += v(i), count += 1.0;
        if (contributed) (*contributed)[k] = true;
      }
    }
    if (count > 0) floor(i) = std::max(floor(i), sum / count);
  }
  return floor;
}

bool confident_converged(const LoopProblem& problem, const LoopOptions& options, const Eigen::VectorXd& noise_variance,
                         double incumbent_misfit, const Eigen::VectorXd& sd_at_incumbent) {
  const double threshold = problem.misfit_threshold_for ? problem.misfit_threshold_for(noise_variance) : problem.misfit_threshold;
  if (!problem.misfit || !std::isfinite(threshold)) return false;
  if (incumbent_misfit > threshold) return false;
  const Eigen::Index m = noise_variance.size();
  if (problem.noise_limit.size()) {
    for (Eigen::Index i = 0; i < m; ++i) {
      if (noise_variance(i) > problem.noise_limit(i)) return false;
    }
  }
  for (Eigen::Index i = 0; i < m; ++i) {
    const double sigma = problem.output_sigma.size() ? problem.output_sigma(i) : 0.0;
    if (sd_at_incumbent(i) > options.confidence * std::sqrt(sigma * sigma + noise_variance(i))) return false;
  }
  return true;
}

Eigen::VectorXd exploration_point(const LoopProblem& problem, const Predictor& predict, const std::vector<Eigen::VectorXd>& known,
                                  SeededRandom& rng) {
  const int d = problem.dimension;
  Eigen::VectorXd best(d), u(d), mean, sd;
  double best_score = -1.0;
  for (int c = 0; c < kExplorationCandidatesPerDimension * d; ++c) {
    for (int k = 0; k < d; ++k) u(k) = rng.uniform();
    if (distance_to(known, u) < kExplorationMinDistance) continue;
    predict(u, mean, sd);
    double score = 0.0;
    for (Eigen::Index i = 0; i < sd.size(); ++i) {
      double scale = problem.output_sigma.size() ? problem.output_sigma(i) : 1.0;
      score += sd(i) / scale;
    }
    if (score > best_score) {
      best_score = score;
      best = u;
    }
  }
  return best;
}

}  // namespace regocal::detail
