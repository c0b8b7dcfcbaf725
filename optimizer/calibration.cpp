#include "optimizer/calibration.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <thread>

#include "optimizer/bayes_loop.hpp"
#include "optimizer/calibration_misfit.hpp"
#include "optimizer/calibration_runner.hpp"
#include "optimizer/least_squares.hpp"
#include "optimizer/linear_parameter.hpp"
#include "optimizer/loop_search.hpp"
#include "optimizer/ridge_breaker.hpp"
#include "optimizer/surrogate_posterior.hpp"
#include "optimizer/unit_box.hpp"

namespace regocal {

namespace {

UnitInterval interval_of(const ParameterSpec& p) { return {p.lower, p.upper, p.log_scale, LogForm::difference_of_logs}; }

}  // namespace

double to_unit(const ParameterSpec& p, double v) { return to_unit(interval_of(p), v); }

double from_unit(const ParameterSpec& p, double u) { return from_unit(interval_of(p), u); }

namespace {

using detail::Misfit;
using detail::Predictor;
using detail::Runner;

// The job's targets as the steps below use them: the misfit with linear parameters profiled,
// which parameters are linear, and sigma and the known noise variance per target.
struct CalibrationProblem {
  int m = 0;  // targets
  int d = 0;  // searched parameters
  int E = 0;  // experiments run per point
  Misfit misfit;
  std::vector<int> linear_params;      // indices into spec.parameters
  std::vector<int> linear_group_size;  // targets per linear parameter
  Eigen::VectorXd sigma, given_noise;  // per target: sigma, noise variance given by the job

  int linear() const { return static_cast<int>(linear_params.size()); }
  // E[chi^2] at the true parameters with this noise floor: the "converged" threshold.
  double threshold(const Eigen::VectorXd& noise) const { return detail::expected_misfit(misfit, linear_group_size, sigma, noise); }
};

CalibrationProblem problem_of(const JobSpec& spec, size_t searched, size_t experiments) {
  CalibrationProblem pb;
  pb.m = static_cast<int>(spec.targets.size());
  pb.d = static_cast<int>(searched);
  pb.E = static_cast<int>(experiments);
  pb.misfit = detail::build_misfit(spec);
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    if (spec.parameters[i].linear) pb.linear_params.push_back(static_cast<int>(i));
  }
  pb.sigma.resize(pb.m);
  pb.given_noise.resize(pb.m);
  for (int j = 0; j < pb.m; ++j) {
    pb.sigma(j) = spec.targets[static_cast<size_t>(j)].sigma;
    pb.given_noise(j) = spec.targets[static_cast<size_t>(j)].noise_sd * spec.targets[static_cast<size_t>(j)].noise_sd;
  }
  pb.linear_group_size = detail::linear_group_sizes(pb.misfit);
  return pb;
}

// Where the surrogates put the optimum, over [u (searched), alpha = k / k0 (linear)].
struct SurrogateOptimum {
  Eigen::VectorXd u_opt;           // unit box of the searched parameters
  Eigen::VectorXd noise_variance;  // the floor in use, per target
  std::vector<OutputSurrogate> gps;
  std::vector<double> alpha;        // k / k0 per linear parameter
  Eigen::MatrixXd covariance_unit;  // over [searched u..., linear alpha...]
  Eigen::MatrixXd jacobian_scaled;  // whitened residuals over the same, alpha scaled to its range
  std::string covariance_note;
  // Per coordinate of the covariance: whether it has a component (> 0.1) in a direction the
  // targets do not constrain at all (J's null space). Only set when J is rank-deficient: Ceres's
  // covariance is then a pseudo-inverse, and such a parameter is never reported determined.
  std::vector<bool> in_null_space;
  // Per searched coordinate: the surrogate optimum sits on the trust region's edge (fit_on_surrogates).
  std::vector<bool> at_trust_bound;
};

// How far (in each searched parameter's unit range) the surrogate optimum may move from the loop's
// best DEM point (fit_on_surrogates).
constexpr double kTrustRadius = 0.15;

// Which coordinates a rank-deficient J leaves unconstrained (SurrogateOptimum::in_null_space):
// right singular vectors of a singular value <= 1e-6 of the largest (J'J's 1e-12 of the pseudo-
// inverse), and every direction beyond J's rows.
std::vector<bool> null_space_coordinates(const Eigen::MatrixXd& J) {
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(J, Eigen::ComputeFullV);
  const Eigen::VectorXd& s = svd.singularValues();
  const Eigen::Index n = J.cols();
  std::vector<bool> out(static_cast<size_t>(n), false);
  for (Eigen::Index i = 0; i < n; ++i) {
    const bool null = i >= s.size() || !(s(i) > 1e-6 * (s.size() ? s(0) : 0.0));
    if (!null) continue;
    for (Eigen::Index k = 0; k < n; ++k) {
      if (std::abs(svd.matrixV()(k, i)) > 0.1) out[static_cast<size_t>(k)] = true;
    }
  }
  return out;
}

// The searched parameters at u (unit box) with the surrogate posterior's standard errors
// (surrogate_posterior.hpp) and the `determined` rule, in spec order: what the result reports,
// what the loop's probe step tests and what the efficiency benchmark asks of its baselines.
std::vector<ParameterEstimate> posterior_estimates(const JobSpec& spec, const CalibrationProblem& pb, const std::vector<int>& searched,
                                                   const Predictor& predict, const Eigen::VectorXd& u, const Eigen::VectorXd& noise,
                                                   detail::PosteriorMoments& post) {
  post = detail::surrogate_posterior(pb.misfit, pb.sigma, noise, predict, pb.d);
  std::vector<ParameterEstimate> out;
  for (int k = 0; k < pb.d; ++k) {
    const ParameterSpec& p = spec.parameters[static_cast<size_t>(searched[static_cast<size_t>(k)])];
    ParameterEstimate e{.name = p.name, .unit = p.unit, .lower = p.lower, .upper = p.upper, .linear = false, .log_scale = p.log_scale};
    e.value = from_unit(p, u(k));
    e.stderr_ = unit_derivative(interval_of(p), u(k)) * std::sqrt(post.covariance(k, k));
    e.at_bound = u(k) <= 1e-9 || u(k) >= 1.0 - 1e-9;
    e.determined = parameter_determined(e);
    out.push_back(e);
  }
  return out;
}

// Whether the surrogates determine every searched parameter, by the rule the result reports
// (parameter_determined) and the same errors as the result (the surrogate posterior, step 2): at
// the loop's incumbent u, with the loop's surrogates and noise floor. Where one is not determined,
// the direction to probe is the posterior's longest axis (the valley the targets leave open) and
// its sd along it.
Determination searched_parameters_determined(const JobSpec& spec, const CalibrationProblem& pb, const std::vector<int>& searched,
                                             const Predictor& predict, const Eigen::VectorXd& u, const Eigen::VectorXd& noise) {
  Determination out;
  if (pb.d == 0) return out;
  detail::PosteriorMoments post;
  for (const ParameterEstimate& e : posterior_estimates(spec, pb, searched, predict, u, noise, post)) {
    if (!e.determined) out.determined = false;
  }
  if (out.determined) return out;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> axes(post.covariance);
  out.direction = axes.eigenvectors().col(pb.d - 1);
  out.direction_sd = std::sqrt(std::max(0.0, axes.eigenvalues()(pb.d - 1)));
  return out;
}

// The Bayesian loop's problem: chi^2 with linear parameters profiled, the noise-aware threshold
// and the DEM runs through the runner.
LoopProblem loop_problem(const CalibrationProblem& pb, Runner& runner, std::string& stage) {
  LoopProblem problem;
  problem.dimension = pb.d;
  problem.outputs = pb.m;
  problem.misfit = [&pb](const Eigen::VectorXd& y) { return pb.misfit(y); };
  problem.output_sigma = pb.sigma;
  problem.misfit_threshold_for = [&pb](const Eigen::VectorXd& noise) { return pb.threshold(noise); };
  // "Converged" needs a floor that resolves every target: one DEM run scattering by more than
  // 2 sigma matches the target by luck (e.g. a heap that barely forms: 14 deg between seeds
  // against a sigma of 1.4 deg). A target that alone fixes its linear parameter is matched
  // exactly whatever its noise, so it has no limit.
  problem.noise_limit.resize(pb.m);
  for (int j = 0; j < pb.m; ++j) {
    const int l = pb.misfit.linear_of[static_cast<size_t>(j)];
    const bool alone = l >= 0 && pb.linear_group_size[static_cast<size_t>(l)] == 1;
    problem.noise_limit(j) = alone ? std::numeric_limits<double>::infinity() : 4.0 * pb.sigma(j) * pb.sigma(j);
  }
  problem.evaluate = [&runner, &stage](const std::vector<Eigen::VectorXd>& pts) {
    auto observations = runner.run(pts, std::vector<int>(pts.size(), 0), stage);
    stage = "search";
    return observations;
  };
  if (runner.spec().probe_undetermined) {
    problem.determined = [&pb, &runner](const auto& predict, const Eigen::VectorXd& u, const Eigen::VectorXd& noise) {
      return searched_parameters_determined(runner.spec(), pb, runner.searched, predict, u, noise);
    };
  }
  problem.replicate = [&runner](const Eigen::VectorXd& u, int r) {
    std::vector<int> offsets;
    for (int i = 1; i <= r; ++i) offsets.push_back(i);
    return runner.run(std::vector<Eigen::VectorXd>(static_cast<size_t>(r), u), offsets, "noise");
  };
  if (const CheapFidelitySpec& cheap = runner.spec().cheap_fidelity; cheap.enabled()) {
    problem.cheap.relative_cost = cheap.relative_cost;
    problem.cheap.initial_points = cheap.initial_points;
    for (const auto& t : runner.spec().targets) problem.cheap.measures.push_back(cheap.experiments.count(t.experiment) > 0);
    problem.cheap.evaluate = [&runner, &stage](const std::vector<Eigen::VectorXd>& pts, const std::vector<Fidelity>& fidelities) {
      auto observations = runner.run(pts, std::vector<int>(pts.size(), 0), stage, nullptr, &fidelities);
      stage = "search";
      return observations;
    };
  }
  return problem;
}

// The job's batch size, or the caller's default, or one point per thread the job may use: the
// batch's runs go to evaluate_batch together, which runs them side by side.
int batch_size_of(const JobSpec& spec, const CalibrationOptions& options) {
  if (spec.batch_size > 0) return spec.batch_size;
  if (options.default_batch_size > 0) return options.default_batch_size;
  if (options.threads > 0) return options.threads;
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// The GP options of every calibration surrogate. Length scales of at least a tenth of the box: a
// DEM result does not vary on a finer scale over a calibration box, and with the loop's ~10-20
// points (noise replicates stacked on a few sites) the likelihood otherwise collapses a noisy
// target's scale to the floor (measured on the engine twin: cohesive h/r at 0.02 in ln gamma), its
// mean is flat between the sites and the Ceres standard error of that parameter came out 40-170 x
// its value.
GpFitOptions calibration_gp_options(const JobSpec& spec) {
  GpFitOptions gp;
  gp.seed = spec.seed + 1;
  gp.min_length_scale = 0.1;
  return gp;
}

LoopOptions loop_options(const JobSpec& spec, const CalibrationProblem& pb, const CalibrationOptions& options, int point_budget) {
  LoopOptions lo;
  lo.budget = point_budget;
  lo.batch_size = batch_size_of(spec, options);
  lo.seed = spec.seed;
  lo.gp = calibration_gp_options(spec);
  lo.noise_replicates = spec.noise_seeds;
  lo.noise_variance = pb.given_noise;
  const std::atomic<bool>* cancel = options.cancel;
  lo.progress = [cancel](const LoopState&) { return !(cancel && cancel->load()); };
  return lo;
}

// Step 1: the Bayesian loop over the searched parameters. Fills the loop's part of the result
// (stop reason, points, outputs, misfit history) and returns the surrogates and the incumbent.
SurrogateOptimum run_search(const JobSpec& spec, const CalibrationProblem& pb, Runner& runner, const CalibrationOptions& options,
                        CalibrationResult& out) {
  // Budget in DEM evaluations: every point runs E experiments; keep E for the check at the optimum.
  const int reserve = options.check_evaluation ? pb.E : 0;
  const int point_budget = (spec.budget - reserve) / std::max(1, pb.E);
  if (point_budget < 2) {
    throw ConfigError("budget", "is too small: " + std::to_string(spec.budget) + " evaluations leave fewer than 2 points of " +
                                    std::to_string(pb.E) + " experiment runs each (plus the check evaluation)");
  }
  std::string stage = "design";
  const LoopOptions lo = loop_options(spec, pb, options, point_budget);
  LoopResult loop = run_bayes_loop(loop_problem(pb, runner, stage), lo);
  out.stop_reason = loop.stop_reason;
  out.batch_size = lo.batch_size;
  out.noise_source = loop.noise_source;
  out.probe_points = loop.probe_points;
  SurrogateOptimum opt;
  opt.noise_variance = loop.noise_variance;
  opt.gps = loop.surrogates;
  opt.u_opt = loop.points.row(loop.incumbent).transpose();
  opt.alpha.assign(pb.linear_params.size(), 1.0);
  out.misfit_history.assign(loop.misfits.data(), loop.misfits.data() + loop.misfits.size());
  out.points.resize(loop.points.rows(), pb.d);
  for (Eigen::Index i = 0; i < loop.points.rows(); ++i) {
    for (int k = 0; k < pb.d; ++k) out.points(i, k) = from_unit(spec.parameters[static_cast<size_t>(runner.searched[static_cast<size_t>(k)])], loop.points(i, k));
  }
  out.outputs = loop.outputs;
  if (spec.cheap_fidelity.enabled()) {
    json noise_sd = json::object();
    for (int j = 0; j < pb.m; ++j) {
      if (spec.cheap_fidelity.experiments.count(spec.targets[static_cast<size_t>(j)].experiment)) {
        noise_sd[spec.targets[static_cast<size_t>(j)].name] = std::sqrt(loop.cheap_noise_variance(j));
      }
    }
    out.fidelities = json{{"cheap", {{"experiments", spec.cheap_fidelity.experiments},
                                     {"relative_cost", spec.cheap_fidelity.relative_cost},
                                     {"points", loop.cheap_points.rows()},
                                     {"failed", loop.cheap_failed},
                                     {"noise_sd", noise_sd}}},
                          {"expensive", {{"points", loop.points.rows()}, {"failed", static_cast<int>(loop.failures.size()) - loop.cheap_failed}}},
                          {"cost_spent_points", loop.cost_spent}};
  }
  return opt;
}

// Jobs with a cheap fidelity: per target, rho and the discrepancy at the optimum (after Ceres).
void describe_discrepancy(const JobSpec& spec, const SurrogateOptimum& opt, CalibrationResult& out) {
  if (out.fidelities.is_null()) return;
  json targets = json::array();
  for (size_t j = 0; j < spec.targets.size(); ++j) {
    const TargetSpec& t = spec.targets[j];
    json row = {{"name", t.name}, {"unit", t.unit}};
    if (const CoKriging* ck = opt.gps[j].cokriging()) {
      const GpPrediction d = ck->predict_delta(opt.u_opt);
      row["cokriged"] = true;
      row["rho"] = ck->rho();
      row["delta_at_optimum"] = d.mean;
      row["delta_sd_at_optimum"] = std::sqrt(d.variance);
      row["cheap_at_optimum"] = ck->predict_cheap(opt.u_opt).mean;
    } else {
      row["cokriged"] = false;  // its experiment has no cheap fidelity: a GP on the expensive runs
    }
    targets.push_back(row);
  }
  out.fidelities["targets"] = targets;
}

// The searched parameters' covariance from the surrogate posterior (surrogate_posterior.hpp)
// instead of Ceres's (J'J)^-1 of the means; the linear parameters keep theirs, and each
// searched-linear cross term keeps its Gauss-Newton correlation at the new sds.
void use_posterior_errors(const CalibrationProblem& pb, SurrogateOptimum& opt) {
  const int d = pb.d;
  if (d == 0) return;
  const detail::PosteriorMoments post = detail::surrogate_posterior(
      pb.misfit, pb.sigma, opt.noise_variance,
      [&opt](const Eigen::VectorXd& u, Eigen::VectorXd& mean, Eigen::VectorXd& sd) { predict_all(opt.gps, u, mean, sd); },
      d);
  Eigen::MatrixXd& cov = opt.covariance_unit;
  const Eigen::Index n = cov.rows();
  for (Eigen::Index k = 0; k < d; ++k) {
    const double ratio = std::sqrt(post.covariance(k, k)) / std::sqrt(std::max(cov(k, k), 1e-300));
    for (Eigen::Index l = d; l < n; ++l) {
      cov(k, l) *= ratio;
      cov(l, k) *= ratio;
    }
  }
  cov.topLeftCorner(d, d) = post.covariance;
  opt.covariance_note += "; the searched parameters' errors: the covariance of the surrogate posterior (likelihood with the surrogates' "
                         "variance, uniform prior on the box, " + std::to_string(post.grid_points) + " grid points), not (J'J)^-1";
}

// Step 2: Ceres on the surrogate means over [u (searched), alpha = k / k0 (linear)], from the
// incumbent: moves the optimum and gives its covariance and Jacobian.
void fit_on_surrogates(const CalibrationProblem& pb, double trust_radius, SurrogateOptimum& opt) {
  const int m = pb.m, d = pb.d, nl = pb.linear();
  const Misfit& misfit = pb.misfit;
  const std::vector<OutputSurrogate>& gps = opt.gps;
  Eigen::VectorXd mean0(m);
  for (int j = 0; j < m; ++j) mean0(j) = gps[static_cast<size_t>(j)].predict(opt.u_opt).mean;
  auto alpha0 = misfit.scales(mean0);
  // The noise floor is measured on outputs at the linear parameters' reference k0; in the residual
  // (alpha g - t) it is scaled by alpha = k / k0 like the output itself.
  Eigen::VectorXd sigma_eff(m);
  for (int j = 0; j < m; ++j) {
    const int l = misfit.linear_of[static_cast<size_t>(j)];
    const double a = l >= 0 ? alpha0[static_cast<size_t>(l)] : 1.0;
    sigma_eff(j) = std::sqrt(pb.sigma(j) * pb.sigma(j) + a * a * opt.noise_variance(j));
  }
  ResidualModel model;
  model.parameters = d + nl;
  model.residuals = m;
  model.evaluate = [&](const double* x, double* r, double* J) {
    Eigen::VectorXd u = Eigen::Map<const Eigen::VectorXd>(x, d);
    for (int j = 0; j < m; ++j) {
      int l = misfit.linear_of[static_cast<size_t>(j)];
      double a = l >= 0 ? x[d + l] : 1.0;
      double g = gps[static_cast<size_t>(j)].predict(u).mean;
      r[j] = (a * g - misfit.targets[static_cast<size_t>(j)]) / sigma_eff(j);
      if (J) {
        Eigen::VectorXd grad = gps[static_cast<size_t>(j)].mean_gradient(u);
        for (int k = 0; k < d; ++k) J[j * (d + nl) + k] = a * grad(k) / sigma_eff(j);
        for (int k = 0; k < nl; ++k) J[j * (d + nl) + d + k] = (k == l) ? g / sigma_eff(j) : 0.0;
      }
    }
  };
  // With a check evaluation to follow, the optimum is sought within kTrustRadius (of each unit
  // range) of the loop's best DEM point: on a ridge the targets leave open, the surrogates' means
  // keep improving into a corner no run has measured, and the check there misses (the main
  // command of session 15: the check moved ~0.4 of the log surface-energy range from the
  // incumbent, to where the bottom slope read 50.5 deg against the surrogate's 42.1 +- 2.2). The
  // errors (use_posterior_errors) still cover the box. Without a check (the diagnosis's fits,
  // which it polishes on DEM runs itself) the fit is unbounded.
  Eigen::VectorXd start(d + nl), lower(d + nl), upper(d + nl);
  start.head(d) = opt.u_opt;
  lower.head(d) = (opt.u_opt.array() - trust_radius).max(0.0);
  upper.head(d) = (opt.u_opt.array() + trust_radius).min(1.0);
  for (int k = 0; k < nl; ++k) {
    start(d + k) = alpha0[static_cast<size_t>(k)];
    lower(d + k) = misfit.linear[static_cast<size_t>(k)].lo;
    upper(d + k) = misfit.linear[static_cast<size_t>(k)].hi;
  }
  LeastSquaresFit fit = fit_least_squares(model, start, lower, upper);
  opt.u_opt = fit.solution.head(d);
  opt.at_trust_bound.assign(static_cast<size_t>(d), false);
  for (int k = 0; k < d; ++k) {
    const bool inner_lo = lower(k) > 0.0 && opt.u_opt(k) <= lower(k) + 1e-9;
    const bool inner_hi = upper(k) < 1.0 && opt.u_opt(k) >= upper(k) - 1e-9;
    opt.at_trust_bound[static_cast<size_t>(k)] = inner_lo || inner_hi;
  }
  for (int k = 0; k < nl; ++k) opt.alpha[static_cast<size_t>(k)] = fit.solution(d + k);
  opt.covariance_unit = fit.covariance;
  opt.covariance_note = fit.covariance_note;
  if (fit.rank_deficient) opt.in_null_space = null_space_coordinates(fit.jacobian);
  use_posterior_errors(pb, opt);
  opt.jacobian_scaled = fit.jacobian;
  for (int k = 0; k < nl; ++k) opt.jacobian_scaled.col(d + k) *= (upper(d + k) - lower(d + k));  // alpha on its range
}

// Step 4: every linear parameter in closed form from the simulated fields at the optimum (the
// surrogate means when there is no check evaluation).
std::vector<LinearSolution> solve_linear_parameters(const JobSpec& spec, const CalibrationProblem& pb, const SurrogateOptimum& opt,
                                                    const Eigen::VectorXd* y_check) {
  std::vector<LinearSolution> linear_solutions;
  for (size_t k = 0; k < pb.linear_params.size(); ++k) {
    const auto& p = spec.parameters[static_cast<size_t>(pb.linear_params[k])];
    std::vector<double> f, t, s;
    for (int j = 0; j < pb.m; ++j) {
      if (pb.misfit.linear_of[static_cast<size_t>(j)] != static_cast<int>(k)) continue;
      f.push_back(y_check ? (*y_check)(j) : opt.gps[static_cast<size_t>(j)].predict(opt.u_opt).mean);
      t.push_back(pb.misfit.targets[static_cast<size_t>(j)]);
      // Noise measured at k0 (the fields f are at k0), scaled by k / k0 of the surrogate fit (1
      // without searched parameters).
      s.push_back(std::sqrt(pb.sigma(j) * pb.sigma(j) + opt.alpha[k] * opt.alpha[k] * opt.noise_variance(j)));
    }
    linear_solutions.push_back(solve_linear_parameter(Eigen::Map<Eigen::VectorXd>(f.data(), static_cast<Eigen::Index>(f.size())),
                                                      Eigen::Map<Eigen::VectorXd>(t.data(), static_cast<Eigen::Index>(t.size())),
                                                      Eigen::Map<Eigen::VectorXd>(s.data(), static_cast<Eigen::Index>(s.size())),
                                                      p.reference, p.lower, p.upper));
  }
  return linear_solutions;
}

// Step 5: values and standard errors in physical units, spec order; the names in covariance order
// (searched, then linear) go to correlation_names.
void estimate_parameters(const JobSpec& spec, const CalibrationProblem& pb, const Runner& runner, const SurrogateOptimum& opt,
                         const std::vector<LinearSolution>& linear_solutions, CalibrationResult& out) {
  const int d = pb.d, nl = pb.linear();
  const auto& searched = runner.searched;
  const auto& linear_params = pb.linear_params;
  Eigen::VectorXd scale(d + nl);
  for (int k = 0; k < d; ++k) {
    scale(k) = unit_derivative(interval_of(spec.parameters[static_cast<size_t>(searched[static_cast<size_t>(k)])]), opt.u_opt(k));
  }
  for (int k = 0; k < nl; ++k) scale(d + k) = spec.parameters[static_cast<size_t>(linear_params[static_cast<size_t>(k)])].reference;
  for (int k = 0; k < d; ++k) out.correlation_names.push_back(spec.parameters[static_cast<size_t>(searched[static_cast<size_t>(k)])].name);
  for (int k = 0; k < nl; ++k) out.correlation_names.push_back(spec.parameters[static_cast<size_t>(linear_params[static_cast<size_t>(k)])].name);
  Eigen::MatrixXd cov_phys;
  if (d > 0) cov_phys = scale.asDiagonal() * opt.covariance_unit * scale.asDiagonal();
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    const auto& p = spec.parameters[i];
    ParameterEstimate e{.name = p.name, .unit = p.unit, .lower = p.lower, .upper = p.upper, .linear = p.linear, .log_scale = p.log_scale};
    size_t coordinate = 0;  // its index in the covariance (searched first, then linear)
    if (p.linear) {
      size_t k = static_cast<size_t>(std::find(linear_params.begin(), linear_params.end(), static_cast<int>(i)) - linear_params.begin());
      coordinate = static_cast<size_t>(d) + k;
      e.value = linear_solutions[k].value;
      e.stderr_ = linear_solutions[k].stderr_;
      e.clipped = linear_solutions[k].clipped;
    } else {
      int k = static_cast<int>(std::find(searched.begin(), searched.end(), static_cast<int>(i)) - searched.begin());
      coordinate = static_cast<size_t>(k);
      e.value = from_unit(p, opt.u_opt(k));
      e.stderr_ = std::sqrt(std::max(0.0, cov_phys(k, k)));
      e.at_bound = opt.u_opt(k) <= 1e-9 || opt.u_opt(k) >= 1.0 - 1e-9;
      e.at_trust_bound = static_cast<size_t>(k) < opt.at_trust_bound.size() && opt.at_trust_bound[static_cast<size_t>(k)];
    }
    e.determined = parameter_determined(e);
    if (coordinate < opt.in_null_space.size() && opt.in_null_space[coordinate]) e.determined = false;
    out.parameters.push_back(e);
  }
  out.covariance_note = d > 0 ? opt.covariance_note : "only linear parameters: standard errors from the weighted least-squares fit";
}

// Step 6: correlations and the ridge diagnosis, with the target or experiment that would break it.
void describe_ridge(const JobSpec& spec, const CalibrationProblem& pb, const Runner& runner, const SurrogateOptimum& opt,
                    CalibrationResult& out) {
  const int d = pb.d;
  if (d == 0) {
    out.correlations = Eigen::MatrixXd::Identity(pb.linear(), pb.linear());
    return;
  }
  out.correlations = correlation_matrix(opt.covariance_unit);
  const Eigen::MatrixXd& jacobian = opt.jacobian_scaled;
  RidgeAnalysis ra = analyse_ridge(jacobian, out.correlations);
  out.ridge.present = ra.present;
  out.ridge.condition_number = ra.condition_number;
  out.ridge.max_abs_correlation = ra.max_abs_correlation;
  out.ridge.direction.assign(ra.direction.data(), ra.direction.data() + ra.direction.size());
  if (!ra.present) return;
  for (int idx : ra.parameters) out.ridge.parameters.push_back(out.correlation_names[static_cast<size_t>(idx)]);
  // How perpendicular the current targets' gradients are to the ridge (largest |cos|).
  double target_cos = 0.0;
  for (Eigen::Index j = 0; j < jacobian.rows(); ++j) {
    double n = jacobian.row(j).norm();
    if (n > 0) target_cos = std::max(target_cos, std::abs(jacobian.row(j).dot(ra.direction)) / n);
  }
  out.ridge.breaker = detail::ridge_breaker(spec, runner, opt.u_opt, ra.direction.head(d), out.ridge.parameters, target_cos);
}

// Step 7: surrogate and DEM side by side per target, linear parameters applied; the misfits.
void compare_residuals(const JobSpec& spec, const CalibrationProblem& pb, const SurrogateOptimum& opt,
                       const std::vector<LinearSolution>& linear_solutions, const Eigen::VectorXd& y_check, bool have_check,
                       CalibrationResult& out) {
  std::vector<double> alpha_final(pb.linear_params.size());
  for (size_t k = 0; k < pb.linear_params.size(); ++k) {
    alpha_final[k] = linear_solutions[k].value / spec.parameters[static_cast<size_t>(pb.linear_params[k])].reference;
  }
  out.misfit = 0.0;
  out.surrogate_misfit = 0.0;
  for (int j = 0; j < pb.m; ++j) {
    const auto& t = spec.targets[static_cast<size_t>(j)];
    int l = pb.misfit.linear_of[static_cast<size_t>(j)];
    double a = l >= 0 ? alpha_final[static_cast<size_t>(l)] : 1.0;
    TargetResidual r{.name = t.name, .experiment = t.experiment, .field = t.field, .unit = t.unit, .measured = t.value, .sigma = t.sigma,
                     .noise_sd = std::sqrt(opt.noise_variance(j))};
    if (pb.d > 0) {
      auto p = opt.gps[static_cast<size_t>(j)].predict(opt.u_opt);
      r.surrogate = a * p.mean;
      r.surrogate_sd = std::abs(a) * std::sqrt(p.variance);
    } else {
      r.surrogate = a * y_check(j);
    }
    r.simulated = have_check ? a * y_check(j) : r.surrogate;
    r.residual = (r.simulated - t.value) / t.sigma;
    out.misfit += r.residual * r.residual;
    out.surrogate_misfit += std::pow((r.surrogate - t.value) / t.sigma, 2);
    out.residuals.push_back(r);
    out.linear_scale.push_back(a);
  }
}

// Step 8: for each parameter the targets leave undetermined, what would determine it, from each
// target's share of its information in the whitened Jacobian of the final fit.
void explain_undetermined(const JobSpec& spec, const CalibrationProblem& pb, const Runner& runner, const SurrogateOptimum& opt,
                          CalibrationResult& out) {
  const Eigen::MatrixXd& J = opt.jacobian_scaled;
  if (J.rows() != pb.m || out.residuals.size() != static_cast<size_t>(pb.m) || out.parameters.size() != spec.parameters.size()) return;
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    ParameterEstimate& e = out.parameters[i];
    if (e.determined) continue;
    const auto& ids = e.linear ? pb.linear_params : runner.searched;
    const auto at = std::find(ids.begin(), ids.end(), static_cast<int>(i));
    const Eigen::Index c = (e.linear ? pb.d : 0) + (at - ids.begin());
    if (at == ids.end() || c >= J.cols() || !(J.col(c).squaredNorm() > 0.0)) continue;
    std::vector<TargetInformation> info;
    for (int j = 0; j < pb.m; ++j) {
      const TargetResidual& r = out.residuals[static_cast<size_t>(j)];
      info.push_back({r.name, J(j, c) * J(j, c) / J.col(c).squaredNorm(), r.sigma, r.noise_sd});
    }
    e.would_determine = what_would_determine(e, info);
  }
}

// The widest standard error the "determined" rule accepts (parameter_determined; inverted by
// what_would_determine): 15 % of the range (of ln(upper / lower) times the value on a log scale),
// 20 % of a linear parameter's value; -inf where no error would do (a zero linear value, a
// non-positive log-scale one).
double determined_stderr_limit(const ParameterEstimate& p) {
  constexpr double kSearchedShare = 0.15, kLinearRelative = 0.2;
  const double none = -std::numeric_limits<double>::infinity();
  if (p.linear) return p.value != 0.0 ? kLinearRelative * std::abs(p.value) : none;
  if (p.log_scale) return p.value > 0.0 ? kSearchedShare * std::log(p.upper / p.lower) * p.value : none;
  return kSearchedShare * (p.upper - p.lower);
}
}  // namespace

bool parameter_determined(const ParameterEstimate& p) {
  if (!std::isfinite(p.stderr_) || !std::isfinite(p.value)) return false;
  return p.stderr_ <= determined_stderr_limit(p);
}

std::string what_would_determine(const ParameterEstimate& p, const std::vector<TargetInformation>& targets) {
  if (p.determined || targets.empty() || !(p.stderr_ > 0.0) || !std::isfinite(p.stderr_)) return "";
  const double allowed = determined_stderr_limit(p);
  if (!(allowed > 0.0)) return "";
  const double factor = p.stderr_ / allowed;
  const TargetInformation& t = *std::max_element(targets.begin(), targets.end(), [](const auto& a, const auto& b) { return a.share < b.share; });
  const double now = std::hypot(t.sigma, t.noise_sd), needed = now / factor;
  std::ostringstream o;
  o.precision(2);
  o << "its error must shrink " << factor << "x; " << std::lround(100 * t.share) << " % of what is known about it comes from '" << t.name
    << "' (lab sigma " << t.sigma << ", DEM seed noise " << t.noise_sd << "): ";
  // The seed noise of a mean of S seeds falls as 1/sqrt(S): S' / S = noise^2 / (needed^2 - sigma^2).
  if (t.noise_sd > t.sigma && needed > t.sigma) {
    o << "about " << std::pow(t.noise_sd, 2) / (needed * needed - t.sigma * t.sigma) << "x the seeds of its experiment";
  } else if (needed > t.noise_sd) {
    o << "a lab reading with sigma <= " << std::sqrt(needed * needed - t.noise_sd * t.noise_sd);
  } else {
    o << "a lab reading with sigma below " << needed << " and more seeds (the seed noise alone exceeds that)";
  }
  return o.str();
}

CalibrationResult calibrate(const JobSpec& spec, Evaluator& evaluator, const CalibrationOptions& options) {
  Runner runner(spec, evaluator, options);
  CalibrationResult out;
  out.name = spec.name;
  out.simulant = spec.simulant;
  for (const auto& h : spec.held) out.held_parameters.push_back({{"name", h.name}, {"value", h.value}, {"unit", h.unit}, {"why", h.why}});
  out.searched = runner.searched;
  out.fidelity = json::object();
  for (const auto& [id, f] : spec.fidelity) out.fidelity[id] = f;
  const CalibrationProblem pb = problem_of(spec, runner.searched.size(), runner.experiments());
  runner.misfit_fn = [&pb](const Eigen::VectorXd& y) { return pb.misfit(y); };

  // Steps 1-2: the loop and Ceres on its surrogates; without searched parameters only the linear
  // solve below is left.
  SurrogateOptimum opt;
  if (pb.d == 0) {
    out.stop_reason = "linear_only";
    opt.u_opt.resize(0);
    opt.noise_variance = pb.given_noise;
    opt.alpha.assign(pb.linear_params.size(), 1.0);
  } else {
    opt = run_search(spec, pb, runner, options, out);
    fit_on_surrogates(pb, options.check_evaluation ? kTrustRadius : 1.0, opt);
    describe_discrepancy(spec, opt, out);
  }

  // Step 3: the check evaluation at the optimum (through the Evaluator, like every DEM run).
  Eigen::VectorXd y_check(pb.m);
  bool have_check = false;
  if (options.check_evaluation || pb.d == 0) {
    std::map<std::string, json> raw;
    Observation check = runner.run({opt.u_opt}, {0}, "check", &raw)[0];
    out.check_evaluation = json::object();
    for (const auto& [id, r] : raw) out.check_evaluation[id] = r;
    if (check.failure.empty()) {
      y_check = check.y;
      have_check = true;
    } else if (pb.d == 0) {
      throw SimulationError("the only evaluation (linear parameters only) failed: " + check.failure);
    } else {
      out.check_failure = check.failure;
    }
  }

  const std::vector<LinearSolution> linear_solutions = solve_linear_parameters(spec, pb, opt, have_check ? &y_check : nullptr);
  estimate_parameters(spec, pb, runner, opt, linear_solutions, out);
  describe_ridge(spec, pb, runner, opt, out);
  compare_residuals(spec, pb, opt, linear_solutions, y_check, have_check, out);
  explain_undetermined(spec, pb, runner, opt, out);
  if (!out.check_failure.empty()) {
    // No DEM value at the optimum: the surrogate's stays beside a NaN, never in its place.
    for (auto& r : out.residuals) r.simulated = r.residual = std::nan("");
    out.misfit = std::nan("");
  }
  out.misfit_threshold = pb.threshold(opt.noise_variance);
  if (have_check) out.misfit_history.push_back(out.misfit);
  out.surrogates = std::move(opt.gps);
  out.evaluations_simulated = runner.simulated;
  out.evaluations_cached = runner.cached;
  out.evaluations_failed = runner.failed;
  out.failures = json(runner.failures);
  runner.best_misfit = std::min(runner.best_misfit, out.misfit);
  runner.report("done");
  return out;
}

PointEstimate estimate_at(const JobSpec& spec, const Eigen::MatrixXd& points, const Eigen::MatrixXd& outputs,
                          const Eigen::MatrixXd& noise_variance, const Eigen::VectorXd& u) {
  const std::vector<int> searched = searched_parameters(spec);
  const CalibrationProblem pb = problem_of(spec, searched.size(), target_experiments(spec).size());
  if (pb.d == 0) throw ConfigError("parameters", "estimate_at needs at least one searched parameter");
  if (points.cols() != pb.d || u.size() != pb.d || outputs.cols() != pb.m || points.rows() != outputs.rows() ||
      noise_variance.rows() != points.rows() || noise_variance.cols() != pb.m || points.rows() < 2) {
    throw std::invalid_argument("estimate_at: sizes disagree (points n x " + std::to_string(pb.d) + ", outputs and noise n x " +
                                std::to_string(pb.m) + ", u " + std::to_string(pb.d) + ", n >= 2)");
  }
  std::vector<Eigen::VectorXd> measured;
  for (Eigen::Index i = 0; i < noise_variance.rows(); ++i) measured.push_back(noise_variance.row(i).transpose());
  PointEstimate out;
  out.noise_variance = detail::pooled_variance({&measured}, pb.given_noise, nullptr);
  const std::vector<GaussianProcess> gps = fit_surrogates(points, outputs, out.noise_variance, calibration_gp_options(spec));
  detail::PosteriorMoments post;
  out.parameters = posterior_estimates(
      spec, pb, searched, [&gps](const Eigen::VectorXd& x, Eigen::VectorXd& mean, Eigen::VectorXd& sd) { predict_all(gps, x, mean, sd); }, u,
      out.noise_variance, post);
  out.misfit_threshold = pb.threshold(out.noise_variance);
  return out;
}

}  // namespace regocal
