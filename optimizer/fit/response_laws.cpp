#include "optimizer/fit/response_laws.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>

#include "optimizer/ceres_options.hpp"

namespace regocal {

namespace {

struct LogisticResidual {
  double mu, phi;
  template <typename T>
  bool operator()(const T* p, T* r) const {
    // p = {L, k, mu_i, phi0}
    r[0] = p[0] / (T(1.0) + exp(-p[1] * (T(mu) - p[2]))) + p[3] - T(phi);
    return true;
  }
};

struct LinearResidual {
  double x, phi;
  template <typename T>
  bool operator()(const T* p, T* r) const {
    r[0] = p[0] * T(x) + p[1] - T(phi);
    return true;
  }
};

void check_data(const std::vector<double>& x, const std::vector<double>& y, size_t min_points, size_t min_distinct,
                const std::string& what) {
  if (x.size() != y.size()) throw std::invalid_argument(what + ": x and phi have different lengths");
  for (size_t i = 0; i < x.size(); ++i)
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) throw std::invalid_argument(what + ": non-finite data point");
  if (x.size() < min_points) {
    throw std::invalid_argument(what + ": needs at least " + std::to_string(min_points) + " points, got " +
                                std::to_string(x.size()));
  }
  if (std::set<double>(x.begin(), x.end()).size() < min_distinct) {
    throw std::invalid_argument(what + ": needs at least " + std::to_string(min_distinct) + " distinct x values");
  }
}

// Solves the problem in place; fills value, stderr, R^2. `residual` evaluates one point's residual.
template <typename Functor, int P>
LawFit solve(const std::vector<double>& x, const std::vector<double>& y, double* params,
             const std::vector<std::pair<int, std::pair<double, double>>>& bounds, double* final_cost) {
  ceres::Problem problem;
  for (size_t i = 0; i < x.size(); ++i) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Functor, 1, P>(new Functor{x[i], y[i]}), nullptr, params);
  }
  for (const auto& b : bounds) set_parameter_bounds(problem, params, b.first, b.second.first, b.second.second);
  const ceres::Solver::Options options = dense_qr_options(500, 1e-14);
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  *final_cost = summary.final_cost;

  LawFit fit;
  fit.points = static_cast<int>(x.size());
  fit.converged = summary.termination_type == ceres::CONVERGENCE;
  fit.values.assign(params, params + P);
  fit.stderrs.assign(P, std::numeric_limits<double>::quiet_NaN());
  const double ssr = 2.0 * summary.final_cost;
  double mean = 0;
  for (double v : y) mean += v;
  mean /= y.size();
  double sst = 0;
  for (double v : y) sst += (v - mean) * (v - mean);
  fit.r_squared = sst > 0 ? 1.0 - ssr / sst : 1.0;
  fit.rms_residual = std::sqrt(ssr / x.size());
  const int dof = static_cast<int>(x.size()) - P;
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;  // tolerates a near-singular J'J (a saturated logistic)
  co.null_space_rank = -1;               // and reports NaN-free results only where defined
  ceres::Covariance covariance(co);
  std::vector<std::pair<const double*, const double*>> blocks = {{params, params}};
  if (dof > 0 && covariance.Compute(blocks, &problem)) {
    double cov[P * P];
    covariance.GetCovarianceBlock(params, params, cov);
    const double s2 = ssr / dof;  // residual variance: the unit-weight covariance times s^2
    for (int i = 0; i < P; ++i) fit.stderrs[i] = std::sqrt(std::max(0.0, cov[i * P + i] * s2));
  } else {
    fit.note = dof > 0 ? "covariance not computable (parameters not identified by these points)"
                       : "no degree of freedom left for standard errors";
  }
  return fit;
}

}  // namespace

double LawFit::value(const std::string& name) const {
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return values[i];
  throw std::out_of_range("LawFit: no parameter " + name);
}

double LawFit::stderr_of(const std::string& name) const {
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return stderrs[i];
  throw std::out_of_range("LawFit: no parameter " + name);
}

nlohmann::json LawFit::to_json() const {
  nlohmann::json params = nlohmann::json::object();
  for (size_t i = 0; i < names.size(); ++i) {
    params[names[i]] = {{"value", values[i]},
                        {"stderr", std::isfinite(stderrs[i]) ? nlohmann::json(stderrs[i]) : nlohmann::json(nullptr)}};
  }
  nlohmann::json j = {{"law", law},           {"parameters", params}, {"r_squared", r_squared},
                      {"rms_residual", rms_residual}, {"points", points}, {"converged", converged}};
  if (!note.empty()) j["note"] = note;
  return j;
}

double logistic_law(double mu, double L_deg, double k, double mu_i, double phi0_deg) {
  return L_deg / (1.0 + std::exp(-k * (mu - mu_i))) + phi0_deg;
}

LawFit fit_logistic_law(const std::vector<double>& mu, const std::vector<double>& phi_deg) {
  check_data(mu, phi_deg, 5, 4, "logistic law (eq 4.1)");
  const auto [lo_it, hi_it] = std::minmax_element(phi_deg.begin(), phi_deg.end());
  const double phi_lo = *lo_it, phi_hi = *hi_it;
  const auto [mu_lo_it, mu_hi_it] = std::minmax_element(mu.begin(), mu.end());
  const double mu_lo = *mu_lo_it, mu_hi = *mu_hi_it, mu_span = mu_hi - mu_lo;
  // Bounds keep the law physical (L >= 0, k > 0: the angle rises with friction) and the
  // inflection within a span around the data; several starts in k and mu_i avoid a local minimum.
  const std::vector<std::pair<int, std::pair<double, double>>> bounds = {
      {0, {0.0, 180.0}}, {1, {1e-3, 1e3}}, {2, {mu_lo - mu_span, mu_hi + mu_span}}, {3, {-90.0, 90.0}}};
  LawFit best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (double k0 : {2.0, 6.0, 15.0, 40.0}) {
    for (double f : {0.1, 0.3, 0.5}) {
      double p[4] = {std::max(phi_hi - phi_lo, 1e-3), k0 / std::max(mu_span, 1e-3), mu_lo + f * mu_span, phi_lo};
      double cost = 0;
      LawFit fit = solve<LogisticResidual, 4>(mu, phi_deg, p, bounds, &cost);
      if (cost < best_cost) best_cost = cost, best = fit;
    }
  }
  best.law = "logistic_eq_4_1";
  best.names = {"L_deg", "k", "mu_i", "phi0_deg"};
  return best;
}

LawFit fit_linear_law(const std::vector<double>& x, const std::vector<double>& phi_deg) {
  check_data(x, phi_deg, 3, 2, "linear law (eq 4.2)");
  double p[2] = {0.0, phi_deg.front()};
  double cost = 0;
  LawFit fit = solve<LinearResidual, 2>(x, phi_deg, p, {}, &cost);
  fit.law = "linear_eq_4_2";
  fit.names = {"a_deg_per_x", "b_deg"};
  return fit;
}

}  // namespace regocal
