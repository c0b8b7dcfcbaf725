#include "optimizer/bayes_loop.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "engine/config/config_reader.hpp"
#include "engine/core/errors.hpp"
#include "optimizer/design.hpp"
#include "optimizer/loop_search.hpp"
#include "optimizer/multifidelity_loop.hpp"
#include "optimizer/option_check.hpp"
#include "optimizer/random.hpp"

namespace regocal {

namespace {

using detail::distance_to;
using detail::kMinSeparation;
using detail::kNegligibleImprovement;
using detail::misfit_of;
using detail::rows;

using detail::kExplorationSeedSalt;
using detail::kIterationSeedStride;
using detail::kMonteCarloSeedOffset;
using detail::kOutputSeedStride;

// Step 5's probe rounds per run: each costs two points; three let the standard error along one
// direction shrink by ~2x (four more points near the incumbent at lengthening steps) on a budget
// of 20-40 points, and stop a direction the targets truly do not see from eating the budget.
constexpr int kMaxProbeRounds = 3;

// The successful evaluations (the failed ones are kept apart: they never reach a surrogate).
struct Data {
  std::vector<Eigen::VectorXd> x, y;
  std::vector<Eigen::VectorXd> noise;  // the observation's own variance per output, NaN = unknown
  std::vector<double> misfit;
  std::vector<bool> replicate;
};

void check_problem(const LoopProblem& problem) {
  if (problem.dimension < 1) throw std::invalid_argument("run_bayes_loop: dimension must be at least 1");
  if (problem.outputs < 1) throw std::invalid_argument("run_bayes_loop: need at least one output");
  if (!problem.evaluate && !problem.cheap.enabled()) throw std::invalid_argument("run_bayes_loop: no evaluate function");
  if (problem.cheap.enabled()) {
    const CheapFidelity& c = problem.cheap;
    if (c.measures.size() != static_cast<size_t>(problem.outputs)) {
      throw std::invalid_argument("run_bayes_loop: cheap.measures must have one entry per output");
    }
    if (std::find(c.measures.begin(), c.measures.end(), true) == c.measures.end()) {
      throw std::invalid_argument("run_bayes_loop: the cheap fidelity measures no output");
    }
    if (!(c.relative_cost > 0.0 && c.relative_cost < 1.0)) {
      throw ConfigError("cheap.relative_cost", "cheap.relative_cost must be in (0, 1) (cost of a cheap evaluation over an expensive one), got " +
                                                   std::to_string(c.relative_cost));
    }
    if (c.initial_points < 0) throw ConfigError("cheap.initial_points", "cheap.initial_points must be >= 0 (0 = 2 max(2d + 1, 5))");
  }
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
        if (probe_undetermined()) {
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
    int n0 = options_.initial_points > 0 ? options_.initial_points : detail::default_initial_points(d_);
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
    std::vector<bool> used;
    Eigen::VectorXd floor = detail::pooled_variance({&noise_at_site_, &data_.noise}, given_noise_, &used);
    const bool from_sites = used[0], from_observations = used[1];
    result_.noise_source = from_observations ? (from_sites ? "replicates and noise sites" : "replicates") : (from_sites ? "noise sites" : "given");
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
    Eigen::VectorXd mean, sd;
    predict_all(gps_, incumbent_point(), mean, sd);
    return detail::confident_converged(problem_, options_, result_.noise_variance, data_.misfit[static_cast<size_t>(incumbent_)], sd);
  }

  // 5. Where the surrogates leave a parameter undetermined at the incumbent: a pair of points at
  // +-h along its least-known direction, refitted on; false (nothing run) when the parameters are
  // determined, the rounds or the budget are spent, or both points would repeat tried ones. h is the
  // standard error along the direction (a probe within it measures nothing the noise does not
  // hide; one much beyond it measures the slope elsewhere), kept to [0.1, 0.25] of the box and
  // lengthened by half each round (a second round at the same h adds points where the first were).
  bool probe_undetermined() {
    if (!problem_.determined || probe_rounds_ >= kMaxProbeRounds) return false;
    const Determination det = problem_.determined(
        [this](const Eigen::VectorXd& x, Eigen::VectorXd& m, Eigen::VectorXd& s) { predict_all(gps_, x, m, s); }, incumbent_point(),
        result_.noise_variance);
    if (det.determined || det.direction.size() != d_ || !(det.direction.norm() > 0.0)) return false;
    if (options_.budget - evaluations_done() < 2) return false;
    const double h = std::clamp(det.direction_sd, 0.1, 0.25) * (1.0 + 0.5 * probe_rounds_);
    std::vector<Eigen::VectorXd> pts, tried = tried_points();
    for (double sign : {1.0, -1.0}) {
      Eigen::VectorXd p = (incumbent_point() + sign * h * det.direction.normalized()).cwiseMax(0.0).cwiseMin(1.0);
      if (distance_to(tried, p) >= kMinSeparation) {
        pts.push_back(p);
        tried.push_back(p);
      }
    }
    ++probe_rounds_;
    if (pts.empty()) return false;
    const size_t from = data_.x.size();
    add(pts, problem_.evaluate(pts), false);
    result_.probe_points += static_cast<int>(pts.size());
    best_ = refit(iteration_);
    record_history(from);
    return true;
  }

  // 3. A batch of up to `count` points by the kriging believer: each chosen point is added to the
  // surrogates at its predicted mean before the next is chosen.
  std::vector<Eigen::VectorXd> believer_batch(int count) {
    std::vector<Eigen::VectorXd> batch;
    std::vector<GaussianProcess> believer = gps_;
    std::vector<Eigen::VectorXd> bx = data_.x, by = data_.y, tried = tried_points();
    for (int j = 0; j < count; ++j) {
      const detail::Predictor predict = [&believer](const Eigen::VectorXd& x, Eigen::VectorXd& mean, Eigen::VectorXd& sd) {
        predict_all(believer, x, mean, sd);
      };
      auto [u, value] = detail::maximise_expected_improvement(problem_, predict, mc_, best_, incumbent_point());
      if (!(value > kNegligibleImprovement * std::max(1.0, std::abs(best_))) || distance_to(tried, u) < kMinSeparation) {
        u = detail::exploration_point(problem_, predict, tried, rng_);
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
    } else if (++stalled_ >= options_.stall_iterations && !probe_undetermined()) {
      // A stall with a parameter undetermined probes first (step 5; measured on the engine twin:
      // the misfit's expected improvement stalled at 51 of 88 runs with the surface energy's
      // stderr at 0.9 of its log range): each further iteration without improvement probes again
      // until the rounds are spent.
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
    for (auto& gp : gps_) result_.surrogates.emplace_back(std::move(gp));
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
  int probe_rounds_ = 0;  // step 5's rounds so far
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
  if (problem.cheap.enabled()) return detail::run_two_fidelity_loop(problem, options);
  return BayesLoop(problem, options).run();
}

}  // namespace regocal
