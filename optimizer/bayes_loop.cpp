#include "optimizer/bayes_loop.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "engine/config/config_reader.hpp"
#include "engine/core/errors.hpp"
#include "optimizer/design.hpp"
#include "optimizer/nlopt_search.hpp"
#include "optimizer/option_check.hpp"
#include "optimizer/random.hpp"

namespace regocal {

namespace {

// Two points closer than this (unit box) count as the same request: the model would learn nothing.
const double kMinSeparation = 1e-6;

// The space-filling start has max(2d + 1, 5) points: 2d + 1 resolves a slope and a curvature per
// coordinate; 5 keeps a one- or two-parameter GP from being fitted on 3 points.
constexpr int kInitialPointsPerDimension = 2, kMinInitialPoints = 5;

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

// EI below this fraction of the incumbent's misfit (at least of 1) counts as nothing to offer.
constexpr double kNegligibleImprovement = 1e-12;

// Seed salts: every random stream of the loop derives from options.seed (and gp.seed), so a run is
// reproducible; the salts keep the streams apart. The Latin hypercube uses the seed itself.
//  - exploration candidates: XOR with 2^64 / golden ratio (the splitmix64 increment), which flips
//    about half the bits, so the stream does not start in step with the design's;
//  - Monte Carlo draws of EI: seed + 17, any fixed offset off the design's seed;
//  - GP restarts: + 7919 (the 1000th prime) per output and + 104729 (the 10000th prime) per
//    iteration, so no two GPs of one run draw the same restart points.
constexpr uint64_t kExplorationSeedSalt = 0x9e3779b97f4a7c15ULL;
constexpr uint64_t kMonteCarloSeedOffset = 17;
constexpr uint64_t kOutputSeedStride = 7919;
constexpr uint64_t kIterationSeedStride = 104729;

// The successful evaluations (the failed ones are kept apart: they never reach a surrogate).
struct Data {
  std::vector<Eigen::VectorXd> x, y;
  std::vector<Eigen::VectorXd> noise;  // the observation's own variance per output, NaN = unknown
  std::vector<double> misfit;
  std::vector<bool> replicate;
};

Eigen::MatrixXd rows(const std::vector<Eigen::VectorXd>& v, Eigen::Index cols) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(v.size()), cols);
  for (size_t i = 0; i < v.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  return m;
}

// Mean and sd of every output's GP at u.
void predict_all(const std::vector<GaussianProcess>& gps, const Eigen::VectorXd& u, Eigen::VectorXd& mean, Eigen::VectorXd& sd) {
  const size_t m = gps.size();
  mean.resize(static_cast<Eigen::Index>(m));
  sd.resize(static_cast<Eigen::Index>(m));
  for (size_t i = 0; i < m; ++i) {
    auto p = gps[i].predict(u);
    mean(static_cast<Eigen::Index>(i)) = p.mean;
    sd(static_cast<Eigen::Index>(i)) = std::sqrt(p.variance);
  }
}

double misfit_of(const LoopProblem& problem, const Eigen::VectorXd& y) {
  return problem.misfit ? problem.misfit(y) : y(0);
}

// The expected improvement of the misfit over `best` under the surrogates `gps`.
struct Acquisition {
  const LoopProblem& problem;
  const std::vector<GaussianProcess>& gps;
  const MonteCarloImprovement& mc;
  double best;

  double operator()(const std::vector<double>& u, std::vector<double>& grad) const {
    if (!grad.empty()) std::fill(grad.begin(), grad.end(), 0.0);
    Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(u.data(), static_cast<Eigen::Index>(u.size()));
    Eigen::VectorXd mean, sd;
    predict_all(gps, x, mean, sd);
    if (!problem.misfit) return expected_improvement(mean(0), sd(0), best);
    return mc.expected_improvement(mean, sd, best, problem.misfit);
  }
};

double distance_to(const std::vector<Eigen::VectorXd>& pts, const Eigen::VectorXd& u) {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& p : pts) d = std::min(d, (p - u).norm());
  return d;
}

// Maximises the acquisition over the unit box: DIRECT-L for the global picture, then BOBYQA from
// DIRECT's best point and from the incumbent. Returns the best point and its value.
std::pair<Eigen::VectorXd, double> maximise_acquisition(const Acquisition& acquisition, int d, const Eigen::VectorXd& incumbent) {
  const NloptObjective objective = [&acquisition](const std::vector<double>& u, std::vector<double>& grad) {
    return acquisition(u, grad);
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
Eigen::VectorXd exploration_point(const LoopProblem& problem, const std::vector<GaussianProcess>& gps,
                                  const std::vector<Eigen::VectorXd>& known, SeededRandom& rng) {
  const int d = problem.dimension;
  Eigen::VectorXd best(d), u(d), mean, sd;
  double best_score = -1.0;
  for (int c = 0; c < kExplorationCandidatesPerDimension * d; ++c) {
    for (int k = 0; k < d; ++k) u(k) = rng.uniform();
    if (distance_to(known, u) < kExplorationMinDistance) continue;
    predict_all(gps, u, mean, sd);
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

void check_problem(const LoopProblem& problem) {
  if (problem.dimension < 1) throw std::invalid_argument("run_bayes_loop: dimension must be at least 1");
  if (problem.outputs < 1) throw std::invalid_argument("run_bayes_loop: need at least one output");
  if (!problem.evaluate) throw std::invalid_argument("run_bayes_loop: no evaluate function");
  if (!problem.misfit && problem.outputs != 1) throw std::invalid_argument("run_bayes_loop: without a misfit there must be one output");
}

// The state of one run of the loop: the data so far, the surrogates, the incumbent, the noise sites
// and the stall counter; each stage of the header's outline is one method.
class BayesLoop {
 public:
  BayesLoop(const LoopProblem& problem, const LoopOptions& options)
      : problem_(problem),
        options_(options),
        d_(problem.dimension),
        m_(problem.outputs),
        noise_replicates_(problem.replicate ? options.noise_replicates : 0),
        rng_(options.seed ^ kExplorationSeedSalt),
        mc_(m_, options.mc_samples, options.seed + kMonteCarloSeedOffset) {
    result_.noise_variance = options.noise_variance.size() ? options.noise_variance : Eigen::VectorXd::Zero(m_);
    given_noise_ = result_.noise_variance;
  }

  LoopResult run() {
    space_filling_start();
    // Observations that carry their own noise for every output (S-seed means) need no noise sites.
    if (observations_carry_noise()) noise_replicates_ = 0;
    first_noise_floor();
    stall_reference_ = best_;
    if (!report()) result_.stop_reason = "cancelled";
    while (result_.stop_reason.empty()) {
      if (confident_converged()) {
        // Convergence only at an incumbent whose own scatter is in the pooled floor.
        if (noise_replicates_ > 0 && nearest_site(incumbent_point()).second >= kMinSeparation && remeasure(iteration_)) {
          if (!report()) result_.stop_reason = "cancelled";
          continue;
        }
        result_.stop_reason = "converged";
        break;
      }
      const int remaining = options_.budget - evaluations_done();
      if (remaining <= 0) {
        result_.stop_reason = "budget";
        break;
      }
      search_iteration(remaining);
      if (!report()) result_.stop_reason = "cancelled";
    }
    return finish();
  }

 private:
  const Eigen::VectorXd& incumbent_point() const { return data_.x[static_cast<size_t>(incumbent_)]; }

  // Evaluations spent so far, the failed ones included (they cost a run too).
  int evaluations_done() const { return static_cast<int>(data_.x.size() + failed_x_.size()); }

  // Every point requested so far, failed ones included: none is requested again.
  std::vector<Eigen::VectorXd> tried_points() const {
    std::vector<Eigen::VectorXd> tried = data_.x;
    tried.insert(tried.end(), failed_x_.begin(), failed_x_.end());
    return tried;
  }

  void add(const std::vector<Eigen::VectorXd>& pts, const std::vector<Observation>& obs, bool rep) {
    if (obs.size() != pts.size()) {
      throw std::runtime_error("forward model returned " + std::to_string(obs.size()) + " results for " + std::to_string(pts.size()) + " points");
    }
    for (size_t i = 0; i < pts.size(); ++i) {
      if (!obs[i].failure.empty()) {
        failed_x_.push_back(pts[i]);
        result_.failures.push_back(obs[i].failure);
        continue;
      }
      if (obs[i].y.size() != m_) throw std::runtime_error("forward model returned the wrong number of outputs");
      if (obs[i].noise_variance.size() != 0 && obs[i].noise_variance.size() != m_) {
        throw std::runtime_error("forward model returned a noise variance of the wrong size");
      }
      data_.x.push_back(pts[i]);
      data_.y.push_back(obs[i].y);
      data_.noise.push_back(obs[i].noise_variance.size() ? obs[i].noise_variance : Eigen::VectorXd::Constant(m_, std::nan("")));
      data_.misfit.push_back(misfit_of(problem_, obs[i].y));
      data_.replicate.push_back(rep);
    }
  }

  // True when every successful observation so far carries its own noise for every output.
  bool observations_carry_noise() const {
    for (const auto& v : data_.noise) {
      if (!v.allFinite()) return false;
    }
    return !data_.noise.empty();
  }

  // Refits the surrogates and moves the incumbent to the point of smallest surrogate misfit, whose
  // value it returns.
  double refit(int iteration) {
    result_.noise_variance = pooled_floor();
    GpFitOptions o = options_.gp;
    o.seed = options_.gp.seed + kIterationSeedStride * static_cast<uint64_t>(iteration);
    gps_ = fit_surrogates(rows(data_.x, d_), rows(data_.y, m_), result_.noise_variance, o);
    Eigen::VectorXd mean, sd;
    double best = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < data_.x.size(); ++i) {
      predict_all(gps_, data_.x[i], mean, sd);
      double f = misfit_of(problem_, mean);
      if (f < best) {
        best = f;
        incumbent_ = static_cast<int>(i);
      }
    }
    return best;
  }

  void record_history(size_t from) {
    for (size_t i = from; i < data_.x.size(); ++i) result_.best_history.push_back(data_.misfit[static_cast<size_t>(incumbent_)]);
  }

  // 1. Space-filling start.
  void space_filling_start() {
    int n0 = options_.initial_points > 0 ? options_.initial_points : std::max(kInitialPointsPerDimension * d_ + 1, kMinInitialPoints);
    n0 = std::min(n0, options_.budget);
    Eigen::MatrixXd design = latin_hypercube(n0, d_, options_.seed);
    std::vector<Eigen::VectorXd> pts;
    for (int i = 0; i < n0; ++i) pts.push_back(design.row(i).transpose());
    add(pts, problem_.evaluate(pts), false);
    if (data_.x.size() < 2) {
      throw SimulationError(std::to_string(failed_x_.size()) + " of the " + std::to_string(n0) +
                               " start points failed, fewer than 2 left to fit a surrogate on; the first failure: " +
                               (result_.failures.empty() ? std::string("none") : result_.failures.front()));
    }
    best_ = refit(0);
    record_history(0);
  }

  // 2. Noise floor. Observations that carry their own variance (S-seed means) give it directly:
  // the floor is the mean of those variances, and no point is re-run for it. Otherwise it is
  // measured at the incumbent (replicates with other seeds). One measurement has
  // r degrees of freedom (r replicates + the point itself), so it can be off by a factor 3 either
  // way; the floor in use pools every site measured so far (mean of the site variances). A site is
  // added when the incumbent moves farther than noise_remeasure_distance from every site, and
  // before the loop declares convergence at an unmeasured incumbent (a first floor measured where
  // the heap barely formed made the old loop stop early). A site is never measured twice.
  void first_noise_floor() {
    const size_t from = data_.x.size();
    if (measure_noise()) {
      best_ = refit(0);
      record_history(from);
    }
  }

  std::pair<int, double> nearest_site(const Eigen::VectorXd& u) const {
    int best_site = -1;
    double best_distance = std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < noise_sites_.size(); ++k) {
      double dist = (noise_sites_[k] - u).norm();
      if (dist < best_distance) best_distance = dist, best_site = static_cast<int>(k);
    }
    return std::make_pair(best_site, best_distance);
  }

  // Per output: the mean of every measured variance (noise sites and the observations' own), or
  // the given floor where that is larger or nothing was measured.
  Eigen::VectorXd pooled_floor() {
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(m_), count = Eigen::VectorXd::Zero(m_);
    bool from_sites = false, from_observations = false;
    auto pool = [&](const Eigen::VectorXd& v, bool& source) {
      for (int i = 0; i < m_; ++i) {
        if (!std::isfinite(v(i))) continue;
        sum(i) += v(i), count(i) += 1.0;
        source = true;
      }
    };
    for (const auto& v : noise_at_site_) pool(v, from_sites);
    for (const auto& v : data_.noise) pool(v, from_observations);
    result_.noise_source = from_observations ? (from_sites ? "replicates and noise sites" : "replicates") : (from_sites ? "noise sites" : "given");
    Eigen::VectorXd floor = given_noise_;
    for (int i = 0; i < m_; ++i) {
      if (count(i) > 0) floor(i) = std::max(floor(i), sum(i) / count(i));
    }
    return floor;
  }

  // Measures the floor at the incumbent; false when the budget has no room or it was measured there.
  // A site whose replicates all failed is still a site (it is not tried again) but measures nothing.
  bool measure_noise() {
    if (noise_replicates_ == 0 || options_.budget - evaluations_done() < noise_replicates_) return false;
    Eigen::VectorXd x0 = incumbent_point();
    if (nearest_site(x0).second < kMinSeparation) return false;
    std::vector<Observation> reps = problem_.replicate(x0, noise_replicates_);
    // The replicates first, then the incumbent's own run (the order of the sums is part of the
    // result: the loop's path depends on the floor's last bits).
    std::vector<Eigen::VectorXd> all;
    for (const auto& r : reps) {
      if (r.failure.empty()) all.push_back(r.y);
    }
    all.push_back(data_.y[static_cast<size_t>(incumbent_)]);
    noise_sites_.push_back(x0);
    if (all.size() > 1) {
      Eigen::MatrixXd Y = rows(all, m_);
      Eigen::VectorXd mean = Y.colwise().mean().transpose();
      noise_at_site_.push_back(((Y.rowwise() - mean.transpose()).array().square().colwise().sum() / static_cast<double>(Y.rows() - 1)).transpose());
    }
    add(std::vector<Eigen::VectorXd>(reps.size(), x0), reps, true);
    result_.noise_variance = pooled_floor();
    return true;
  }

  // Re-measures the floor at the incumbent (then refits); true when it did.
  bool remeasure(int it) {
    size_t from = data_.x.size();
    if (!measure_noise()) return false;
    best_ = refit(it);
    record_history(from);
    return true;
  }

  // Scatter of the misfit caused by the noise floor alone: improvements below it are not chased.
  double noise_scatter() const {
    Eigen::VectorXd sd = result_.noise_variance.cwiseSqrt();
    if (sd.isZero()) return 0.0;
    const Eigen::VectorXd& y = data_.y[static_cast<size_t>(incumbent_)];
    if (!problem_.misfit) return sd(0);
    return mc_.misfit_moments(y, sd, problem_.misfit).second;
  }

  // 4. The incumbent's misfit is within the threshold and the surrogates are confident there.
  bool confident_converged() const {
    double threshold = problem_.misfit_threshold_for ? problem_.misfit_threshold_for(result_.noise_variance) : problem_.misfit_threshold;
    if (!problem_.misfit || !std::isfinite(threshold)) return false;
    if (data_.misfit[static_cast<size_t>(incumbent_)] > threshold) return false;
    // Where one run scatters by more than the limit, a match within the threshold is luck.
    if (problem_.noise_limit.size()) {
      for (int i = 0; i < m_; ++i) {
        if (result_.noise_variance(i) > problem_.noise_limit(i)) return false;
      }
    }
    Eigen::VectorXd mean, sd;
    predict_all(gps_, incumbent_point(), mean, sd);
    for (int i = 0; i < m_; ++i) {
      double sigma = problem_.output_sigma.size() ? problem_.output_sigma(i) : 0.0;
      if (sd(i) > options_.confidence * std::sqrt(sigma * sigma + result_.noise_variance(i))) return false;
    }
    return true;
  }

  // 3. A batch of up to `count` points by the kriging believer: each chosen point is added to the
  // surrogates at its predicted mean before the next is chosen.
  std::vector<Eigen::VectorXd> believer_batch(int count) {
    std::vector<Eigen::VectorXd> batch;
    std::vector<GaussianProcess> believer = gps_;
    std::vector<Eigen::VectorXd> bx = data_.x, by = data_.y, tried = tried_points();
    for (int j = 0; j < count; ++j) {
      const Acquisition acquisition{problem_, believer, mc_, best_};
      auto [u, value] = maximise_acquisition(acquisition, d_, incumbent_point());
      if (!(value > kNegligibleImprovement * std::max(1.0, std::abs(best_))) || distance_to(tried, u) < kMinSeparation) {
        u = exploration_point(problem_, believer, tried, rng_);
      }
      batch.push_back(u);
      tried.push_back(u);
      Eigen::VectorXd mean, sd;
      predict_all(believer, u, mean, sd);
      bx.push_back(u);
      by.push_back(mean);
      if (j + 1 < count) {
        Eigen::MatrixXd X = rows(bx, d_), Y = rows(by, m_);
        for (int i = 0; i < m_; ++i) {
          believer[static_cast<size_t>(i)].condition(X, Y.col(i), Eigen::VectorXd::Constant(X.rows(), result_.noise_variance(i)));
        }
      }
    }
    return batch;
  }

  // One iteration: a batch evaluated, the surrogates refitted, the floor re-measured where the
  // incumbent moved away from every site, and the stall counter updated.
  void search_iteration(int remaining) {
    ++iteration_;
    std::vector<Eigen::VectorXd> batch = believer_batch(std::min(options_.batch_size, remaining));
    size_t from = data_.x.size();
    add(batch, problem_.evaluate(batch), false);
    best_ = refit(iteration_);
    record_history(from);
    // The incumbent moved away from every site whose floor is known: measure it there.
    if (noise_replicates_ > 0 && nearest_site(incumbent_point()).second > options_.noise_remeasure_distance) remeasure(iteration_);
    double tolerance = options_.stall_tolerance * std::abs(stall_reference_) + noise_scatter();
    if (best_ < stall_reference_ - tolerance) {
      stall_reference_ = best_;
      stalled_ = 0;
    } else if (++stalled_ >= options_.stall_iterations) {
      result_.stop_reason = "stalled";
    }
  }

  bool report() const {
    if (!options_.progress) return true;
    LoopState st;
    st.evaluations = evaluations_done();
    st.budget = options_.budget;
    st.iteration = iteration_;
    st.best_misfit = data_.misfit[static_cast<size_t>(incumbent_)];
    return options_.progress(st);
  }

  LoopResult finish() {
    result_.points = rows(data_.x, d_);
    result_.outputs = rows(data_.y, m_);
    result_.misfits = Eigen::Map<Eigen::VectorXd>(data_.misfit.data(), static_cast<Eigen::Index>(data_.misfit.size()));
    result_.replicate = data_.replicate;
    result_.failed_points = rows(failed_x_, d_);
    result_.incumbent = incumbent_;
    result_.surrogates = std::move(gps_);
    result_.iterations = iteration_;
    return std::move(result_);
  }

  const LoopProblem& problem_;
  const LoopOptions& options_;
  const int d_, m_;
  int noise_replicates_;  // re-runs per noise site (0: the problem cannot replicate, or needs not)
  SeededRandom rng_;      // exploration candidates
  MonteCarloImprovement mc_;
  Data data_;
  std::vector<Eigen::VectorXd> failed_x_;  // failed evaluations (messages in result_.failures)
  LoopResult result_;
  std::vector<GaussianProcess> gps_;
  int incumbent_ = 0;
  double best_ = 0.0;  // surrogate misfit of the incumbent
  Eigen::VectorXd given_noise_;
  std::vector<Eigen::VectorXd> noise_sites_, noise_at_site_;
  double stall_reference_ = 0.0;
  int stalled_ = 0, iteration_ = 0;
};

}  // namespace

bool LoopOptions::IsValid(std::string* error, std::string* field) const {
  OptionCheck check;
  check.require(budget >= 1, "budget", ">= 1 (forward-model evaluations, replicates included)", budget);
  check.require(initial_points >= 0, "initial_points", ">= 0 (0 = max(2d + 1, 5))", initial_points);
  check.require(batch_size >= 1, "batch_size", ">= 1 (points per iteration)", batch_size);
  check.require(stall_iterations >= 1, "stall_iterations", ">= 1 (iterations without improvement)", stall_iterations);
  check.require(at_least(0.0).contains(stall_tolerance), "stall_tolerance", "a finite number >= 0 (relative)", stall_tolerance);
  check.require(noise_replicates >= 0, "noise_replicates", ">= 0 (re-evaluations per noise site)", noise_replicates);
  check.require(at_least(0.0).contains(noise_remeasure_distance), "noise_remeasure_distance",
                "a finite number >= 0 (unit-box distance)", noise_remeasure_distance);
  for (Eigen::Index i = 0; i < noise_variance.size(); ++i) {
    check.require(at_least(0.0).contains(noise_variance(i)), "noise_variance[" + std::to_string(i) + "]",
                  "a finite variance >= 0 (output units squared)", noise_variance(i));
  }
  // The Monte Carlo draws come in antithetic pairs (z, -z).
  check.require(mc_samples >= 2 && mc_samples % 2 == 0, "mc_samples", "an even number >= 2 (antithetic pairs)", mc_samples);
  check.require(positive().contains(confidence), "confidence", "a finite number > 0 (GP sd per sigma)", confidence);
  std::string gp_error, gp_field;
  if (!gp.IsValid(&gp_error, &gp_field)) check.fail("gp." + gp_field, "gp." + gp_error);
  return check.passed(error, field);
}

std::vector<GaussianProcess> fit_surrogates(const Eigen::MatrixXd& points, const Eigen::MatrixXd& outputs,
                                            const Eigen::VectorXd& noise_variance, const GpFitOptions& options) {
  const Eigen::Index d = points.cols();
  std::vector<GaussianProcess> gps;
  for (Eigen::Index i = 0; i < outputs.cols(); ++i) {
    GaussianProcess gp(Eigen::VectorXd::Zero(d), Eigen::VectorXd::Ones(d));
    GpFitOptions o = options;
    o.seed = options.seed + kOutputSeedStride * static_cast<uint64_t>(i);
    double floor = noise_variance.size() ? noise_variance(i) : 0.0;
    gp.fit(points, outputs.col(i), Eigen::VectorXd::Constant(points.rows(), floor), o);
    gps.push_back(std::move(gp));
  }
  return gps;
}

LoopResult run_bayes_loop(const LoopProblem& problem, const LoopOptions& options) {
  check_problem(problem);
  std::string error, field;
  if (!options.IsValid(&error, &field)) throw ConfigError(field, error);
  return BayesLoop(problem, options).run();
}

}  // namespace regocal
