#include "optimizer/bayes_loop.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "optimizer/design.hpp"
#include "optimizer/nlopt_search.hpp"
#include "optimizer/random.hpp"

namespace regocal {

namespace {

// Two points closer than this (unit box) count as the same request: the model would learn nothing.
const double kMinSeparation = 1e-6;

// Objective calls of the acquisition search per unit-box dimension, plus a base: DIRECT-L divides
// the box into hyper-rectangles and needs a few hundred calls per dimension to resolve a basin of
// ~0.1 of the box; the BOBYQA polish from its best point converges in a few dozen. The acquisition
// is a surrogate (no DEM run), so these cost milliseconds.
constexpr int kDirectEvaluationsPerDimension = 250, kDirectEvaluationsBase = 150;
constexpr int kBobyqaEvaluationsPerDimension = 60, kBobyqaEvaluationsBase = 40;

struct Data {
  std::vector<Eigen::VectorXd> x, y;
  std::vector<double> misfit;
  std::vector<bool> replicate;
};

Eigen::MatrixXd rows(const std::vector<Eigen::VectorXd>& v, Eigen::Index cols) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(v.size()), cols);
  for (size_t i = 0; i < v.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  return m;
}

struct Surrogate {
  const std::vector<GaussianProcess>* gps;
  void predict(const Eigen::VectorXd& u, Eigen::VectorXd& mean, Eigen::VectorXd& sd) const {
    const size_t m = gps->size();
    mean.resize(static_cast<Eigen::Index>(m));
    sd.resize(static_cast<Eigen::Index>(m));
    for (size_t i = 0; i < m; ++i) {
      auto p = (*gps)[i].predict(u);
      mean(static_cast<Eigen::Index>(i)) = p.mean;
      sd(static_cast<Eigen::Index>(i)) = std::sqrt(p.variance);
    }
  }
};

double misfit_of(const LoopProblem& problem, const Eigen::VectorXd& y) {
  return problem.misfit ? problem.misfit(y) : y(0);
}

struct AcquisitionData {
  const LoopProblem* problem;
  const Surrogate* surrogate;
  const MonteCarloImprovement* mc;
  double best;
  int evaluations = 0;
};

double acquisition(const std::vector<double>& u, std::vector<double>& grad, void* data) {
  auto* A = static_cast<AcquisitionData*>(data);
  ++A->evaluations;
  if (!grad.empty()) std::fill(grad.begin(), grad.end(), 0.0);
  Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(u.data(), static_cast<Eigen::Index>(u.size()));
  Eigen::VectorXd mean, sd;
  A->surrogate->predict(x, mean, sd);
  if (!A->problem->misfit) return expected_improvement(mean(0), sd(0), A->best);
  return A->mc->expected_improvement(mean, sd, A->best, A->problem->misfit);
}

double distance_to(const std::vector<Eigen::VectorXd>& pts, const Eigen::VectorXd& u) {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& p : pts) d = std::min(d, (p - u).norm());
  return d;
}

// Maximises the acquisition over the unit box: DIRECT-L for the global picture, then BOBYQA from
// DIRECT's best point and from the incumbent. Returns the best point and its value.
std::pair<Eigen::VectorXd, double> maximise_acquisition(AcquisitionData& data, int d, const Eigen::VectorXd& incumbent) {
  const NloptObjective objective = [&data](const std::vector<double>& u, std::vector<double>& grad) {
    return acquisition(u, grad, &data);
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

// Pure exploration when EI has nothing to offer or repeats a point: among seeded random candidates,
// the one where the surrogates are least certain (sum of sd / sigma), away from every known point.
Eigen::VectorXd exploration_point(const LoopProblem& problem, const Surrogate& s, const std::vector<Eigen::VectorXd>& known,
                                  SeededRandom& rng) {
  const int d = problem.dimension;
  Eigen::VectorXd best(d), u(d), mean, sd;
  double best_score = -1.0;
  for (int c = 0; c < 500 * d; ++c) {
    for (int k = 0; k < d; ++k) u(k) = rng.uniform();
    if (distance_to(known, u) < 1e-3) continue;
    s.predict(u, mean, sd);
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

}  // namespace

std::vector<GaussianProcess> fit_surrogates(const Eigen::MatrixXd& points, const Eigen::MatrixXd& outputs,
                                            const Eigen::VectorXd& noise_variance, const GpFitOptions& options) {
  const Eigen::Index d = points.cols();
  std::vector<GaussianProcess> gps;
  for (Eigen::Index i = 0; i < outputs.cols(); ++i) {
    GaussianProcess gp(Eigen::VectorXd::Zero(d), Eigen::VectorXd::Ones(d));
    GpFitOptions o = options;
    o.seed = options.seed + 7919 * static_cast<uint64_t>(i);
    double floor = noise_variance.size() ? noise_variance(i) : 0.0;
    gp.fit(points, outputs.col(i), Eigen::VectorXd::Constant(points.rows(), floor), o);
    gps.push_back(std::move(gp));
  }
  return gps;
}

LoopResult run_bayes_loop(const LoopProblem& problem, const LoopOptions& options) {
  const int d = problem.dimension, m = problem.outputs;
  if (d < 1) throw std::invalid_argument("run_bayes_loop: dimension must be at least 1");
  if (m < 1) throw std::invalid_argument("run_bayes_loop: need at least one output");
  if (!problem.evaluate) throw std::invalid_argument("run_bayes_loop: no evaluate function");
  if (!problem.misfit && m != 1) throw std::invalid_argument("run_bayes_loop: without a misfit there must be one output");
  const int budget = std::max(1, options.budget);
  const int q = std::max(1, options.batch_size);
  int n0 = options.initial_points > 0 ? options.initial_points : std::max(2 * d + 1, 5);
  n0 = std::min(n0, budget);

  Data data;
  LoopResult result;
  result.noise_variance = options.noise_variance.size() ? options.noise_variance : Eigen::VectorXd::Zero(m);
  SeededRandom rng(options.seed ^ 0x9e3779b97f4a7c15ULL);
  MonteCarloImprovement mc(m, options.mc_samples, options.seed + 17);

  auto add = [&](const std::vector<Eigen::VectorXd>& pts, const std::vector<Eigen::VectorXd>& ys, bool rep) {
    if (ys.size() != pts.size()) throw std::runtime_error("forward model returned " + std::to_string(ys.size()) +
                                                          " results for " + std::to_string(pts.size()) + " points");
    for (size_t i = 0; i < pts.size(); ++i) {
      if (ys[i].size() != m) throw std::runtime_error("forward model returned the wrong number of outputs");
      data.x.push_back(pts[i]);
      data.y.push_back(ys[i]);
      data.misfit.push_back(misfit_of(problem, ys[i]));
      data.replicate.push_back(rep);
    }
  };
  std::vector<GaussianProcess> gps;
  int incumbent = 0;
  auto refit = [&](int iteration) {
    GpFitOptions o = options.gp;
    o.seed = options.gp.seed + 104729 * static_cast<uint64_t>(iteration);
    gps = fit_surrogates(rows(data.x, d), rows(data.y, m), result.noise_variance, o);
    Surrogate s{&gps};
    Eigen::VectorXd mean, sd;
    double best = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < data.x.size(); ++i) {
      s.predict(data.x[i], mean, sd);
      double f = misfit_of(problem, mean);
      if (f < best) {
        best = f;
        incumbent = static_cast<int>(i);
      }
    }
    return best;
  };
  auto record_history = [&](size_t from) {
    for (size_t i = from; i < data.x.size(); ++i) result.best_history.push_back(data.misfit[static_cast<size_t>(incumbent)]);
  };

  // 1. Space-filling start.
  {
    Eigen::MatrixXd design = latin_hypercube(n0, d, options.seed);
    std::vector<Eigen::VectorXd> pts;
    for (int i = 0; i < n0; ++i) pts.push_back(design.row(i).transpose());
    add(pts, problem.evaluate(pts), false);
  }
  double best = refit(0);
  record_history(0);

  // 2. Noise floor measured at the incumbent (replicates with other seeds). One measurement has
  // r degrees of freedom (r replicates + the point itself), so it can be off by a factor 3 either
  // way; the floor in use pools every site measured so far (mean of the site variances). A site is
  // added when the incumbent moves farther than noise_remeasure_distance from every site, and
  // before the loop declares convergence at an unmeasured incumbent (a first floor measured where
  // the heap barely formed made the old loop stop early). A site is never measured twice.
  const Eigen::VectorXd given_noise = result.noise_variance;
  std::vector<Eigen::VectorXd> noise_sites;
  std::vector<Eigen::VectorXd> noise_at_site;
  auto nearest_site = [&](const Eigen::VectorXd& u) {
    int best_site = -1;
    double best_distance = std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < noise_sites.size(); ++k) {
      double dist = (noise_sites[k] - u).norm();
      if (dist < best_distance) best_distance = dist, best_site = static_cast<int>(k);
    }
    return std::make_pair(best_site, best_distance);
  };
  auto pooled_floor = [&]() -> Eigen::VectorXd {
    if (noise_at_site.empty()) return given_noise;
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(m);
    for (const auto& v : noise_at_site) sum += v;
    return given_noise.cwiseMax(sum / static_cast<double>(noise_at_site.size()));
  };
  const int replicates = problem.replicate ? std::max(0, options.noise_replicates) : 0;
  // Measures the floor at the incumbent; false when the budget has no room or it was measured there.
  auto measure_noise = [&]() {
    if (replicates == 0 || budget - static_cast<int>(data.x.size()) < replicates) return false;
    Eigen::VectorXd x0 = data.x[static_cast<size_t>(incumbent)];
    if (nearest_site(x0).second < kMinSeparation) return false;
    std::vector<Eigen::VectorXd> reps = problem.replicate(x0, replicates);
    std::vector<Eigen::VectorXd> all = reps;
    all.push_back(data.y[static_cast<size_t>(incumbent)]);
    Eigen::MatrixXd Y = rows(all, m);
    Eigen::VectorXd mean = Y.colwise().mean().transpose();
    Eigen::VectorXd var = ((Y.rowwise() - mean.transpose()).array().square().colwise().sum() /
                           static_cast<double>(std::max<Eigen::Index>(1, Y.rows() - 1))).transpose();
    noise_sites.push_back(x0);
    noise_at_site.push_back(var);
    result.noise_variance = pooled_floor();
    add(std::vector<Eigen::VectorXd>(reps.size(), x0), reps, true);
    return true;
  };
  if (measure_noise()) {
    size_t from = data.x.size() - static_cast<size_t>(replicates);
    best = refit(0);
    record_history(from);
  }

  // Scatter of the misfit caused by the noise floor alone: improvements below it are not chased.
  auto noise_scatter = [&]() {
    Eigen::VectorXd sd = result.noise_variance.cwiseSqrt();
    if (sd.isZero()) return 0.0;
    const Eigen::VectorXd& y = data.y[static_cast<size_t>(incumbent)];
    if (!problem.misfit) return sd(0);
    return mc.misfit_moments(y, sd, problem.misfit).second;
  };
  auto confident_converged = [&]() {
    double threshold = problem.misfit_threshold_for ? problem.misfit_threshold_for(result.noise_variance) : problem.misfit_threshold;
    if (!problem.misfit || !std::isfinite(threshold)) return false;
    if (data.misfit[static_cast<size_t>(incumbent)] > threshold) return false;
    // Where one run scatters by more than the limit, a match within the threshold is luck.
    if (problem.noise_limit.size()) {
      for (int i = 0; i < m; ++i) {
        if (result.noise_variance(i) > problem.noise_limit(i)) return false;
      }
    }
    Surrogate s{&gps};
    Eigen::VectorXd mean, sd;
    s.predict(data.x[static_cast<size_t>(incumbent)], mean, sd);
    for (int i = 0; i < m; ++i) {
      double sigma = problem.output_sigma.size() ? problem.output_sigma(i) : 0.0;
      if (sd(i) > options.confidence * std::sqrt(sigma * sigma + result.noise_variance(i))) return false;
    }
    return true;
  };

  double stall_reference = best;
  int stalled = 0;
  int iteration = 0;
  auto report = [&]() {
    if (!options.progress) return true;
    LoopState st;
    st.evaluations = static_cast<int>(data.x.size());
    st.budget = budget;
    st.iteration = iteration;
    st.best_misfit = data.misfit[static_cast<size_t>(incumbent)];
    return options.progress(st);
  };
  if (!report()) result.stop_reason = "cancelled";

  // Re-measures the floor at the incumbent (then refits); true when it did.
  auto remeasure = [&](int it) {
    size_t from = data.x.size();
    if (!measure_noise()) return false;
    best = refit(it);
    record_history(from);
    return true;
  };
  while (result.stop_reason.empty()) {
    if (confident_converged()) {
      // Convergence only at an incumbent whose own scatter is in the pooled floor.
      if (replicates > 0 && nearest_site(data.x[static_cast<size_t>(incumbent)]).second >= kMinSeparation && remeasure(iteration)) {
        if (!report()) result.stop_reason = "cancelled";
        continue;
      }
      result.stop_reason = "converged";
      break;
    }
    int remaining = budget - static_cast<int>(data.x.size());
    if (remaining <= 0) {
      result.stop_reason = "budget";
      break;
    }
    ++iteration;
    // 3. A batch by the kriging believer.
    std::vector<Eigen::VectorXd> batch;
    std::vector<GaussianProcess> believer = gps;
    std::vector<Eigen::VectorXd> bx = data.x, by = data.y;
    for (int j = 0; j < std::min(q, remaining); ++j) {
      Surrogate s{&believer};
      AcquisitionData ad{&problem, &s, &mc, best};
      auto [u, value] = maximise_acquisition(ad, d, data.x[static_cast<size_t>(incumbent)]);
      if (!(value > 1e-12 * std::max(1.0, std::abs(best))) || distance_to(bx, u) < kMinSeparation) {
        u = exploration_point(problem, s, bx, rng);
      }
      batch.push_back(u);
      Eigen::VectorXd mean, sd;
      s.predict(u, mean, sd);
      bx.push_back(u);
      by.push_back(mean);
      if (j + 1 < std::min(q, remaining)) {
        Eigen::MatrixXd X = rows(bx, d), Y = rows(by, m);
        for (int i = 0; i < m; ++i) {
          believer[static_cast<size_t>(i)].condition(X, Y.col(i), Eigen::VectorXd::Constant(X.rows(), result.noise_variance(i)));
        }
      }
    }
    size_t from = data.x.size();
    add(batch, problem.evaluate(batch), false);
    best = refit(iteration);
    record_history(from);
    // The incumbent moved away from every site whose floor is known: measure it there.
    if (replicates > 0 && nearest_site(data.x[static_cast<size_t>(incumbent)]).second > options.noise_remeasure_distance) {
      remeasure(iteration);
    }
    double tolerance = options.stall_tolerance * std::abs(stall_reference) + noise_scatter();
    if (best < stall_reference - tolerance) {
      stall_reference = best;
      stalled = 0;
    } else if (++stalled >= options.stall_iterations) {
      result.stop_reason = "stalled";
    }
    if (!report()) result.stop_reason = "cancelled";
  }

  result.points = rows(data.x, d);
  result.outputs = rows(data.y, m);
  result.misfits = Eigen::Map<Eigen::VectorXd>(data.misfit.data(), static_cast<Eigen::Index>(data.misfit.size()));
  result.replicate = data.replicate;
  result.incumbent = incumbent;
  result.surrogates = std::move(gps);
  result.iterations = iteration;
  return result;
}

}  // namespace regocal
