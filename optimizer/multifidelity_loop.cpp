#include "optimizer/multifidelity_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "engine/config/config_reader.hpp"
#include "engine/core/errors.hpp"
#include "optimizer/design.hpp"
#include "optimizer/loop_search.hpp"

namespace regocal::detail {

namespace {

// Expensive start points: max(d + 1, 3), enough for the discrepancy GP to fit a level and a tilt
// per coordinate; the cheap start has twice the single-fidelity loop's points.
constexpr int kMinExpensiveStart = 3;
constexpr int kCheapStartFactor = 2;

// One fidelity's successful evaluations.
struct FidelityData {
  std::vector<Eigen::VectorXd> x, y, noise;  // noise: the observation's own variance, NaN = unknown
  std::vector<double> misfit;                // expensive runs only
};

// Indices of `count` rows of `design`: the one nearest the centre of the box, then each time the row
// farthest from those chosen (greedy maximin), so the expensive start spreads over the cheap one.
std::vector<int> maximin_subset(const Eigen::MatrixXd& design, int count) {
  std::vector<int> chosen;
  const Eigen::VectorXd centre = Eigen::VectorXd::Constant(design.cols(), 0.5);
  int first = 0;
  for (Eigen::Index i = 1; i < design.rows(); ++i) {
    if ((design.row(i).transpose() - centre).norm() < (design.row(first).transpose() - centre).norm()) first = static_cast<int>(i);
  }
  chosen.push_back(first);
  while (static_cast<int>(chosen.size()) < count) {
    int best = -1;
    double best_distance = -1.0;
    for (Eigen::Index i = 0; i < design.rows(); ++i) {
      double dist = std::numeric_limits<double>::infinity();
      for (int c : chosen) dist = std::min(dist, (design.row(i) - design.row(c)).norm());
      if (dist > best_distance) best_distance = dist, best = static_cast<int>(i);
    }
    chosen.push_back(best);
  }
  return chosen;
}

class TwoFidelityLoop {
 public:
  TwoFidelityLoop(const LoopProblem& problem, const LoopOptions& options)
      : problem_(problem),
        options_(options),
        cheap_(problem.cheap),
        d_(problem.dimension),
        m_(problem.outputs),
        rng_(options.seed ^ kExplorationSeedSalt),
        mc_(m_, options.mc_samples, options.seed + kMonteCarloSeedOffset),
        given_(options.noise_variance.size() ? options.noise_variance : Eigen::VectorXd::Zero(m_)) {}

  LoopResult run() {
    start();
    stall_reference_ = best_;
    if (!report()) result_.stop_reason = "cancelled";
    while (result_.stop_reason.empty()) {
      if (converged()) {
        result_.stop_reason = "converged";
        break;
      }
      const double remaining = options_.budget - cost_spent();
      if (remaining < cheap_.relative_cost) {
        result_.stop_reason = "budget";
        break;
      }
      iteration(remaining);
      if (!report()) result_.stop_reason = "cancelled";
    }
    return finish();
  }

 private:
  int failed() const { return static_cast<int>(failed_e_ + failed_c_); }

  double cost_spent() const {
    return static_cast<double>(expensive_.x.size() + failed_e_) + cheap_.relative_cost * static_cast<double>(cheap_data_.x.size() + failed_c_);
  }

  void add(const std::vector<Eigen::VectorXd>& pts, const std::vector<Fidelity>& fidelities, const std::vector<Observation>& obs) {
    if (obs.size() != pts.size()) {
      throw std::runtime_error("forward model returned " + std::to_string(obs.size()) + " results for " + std::to_string(pts.size()) + " points");
    }
    for (size_t i = 0; i < pts.size(); ++i) {
      const bool cheap = fidelities[i] == Fidelity::cheap;
      if (!obs[i].failure.empty()) {
        (cheap ? failed_c_ : failed_e_) += 1;
        failed_x_.push_back(pts[i]);
        result_.failures.push_back((cheap ? "cheap fidelity: " : "expensive fidelity: ") + obs[i].failure);
        continue;
      }
      if (obs[i].y.size() != m_ || (obs[i].noise_variance.size() != 0 && obs[i].noise_variance.size() != m_)) {
        throw std::runtime_error("forward model returned the wrong number of outputs or noise variances");
      }
      FidelityData& data = cheap ? cheap_data_ : expensive_;
      data.x.push_back(pts[i]);
      data.y.push_back(obs[i].y);
      data.noise.push_back(obs[i].noise_variance.size() ? obs[i].noise_variance : Eigen::VectorXd::Constant(m_, std::nan("")));
      if (!cheap) data.misfit.push_back(misfit_of(problem_, obs[i].y));
    }
  }

  // 1. The nested start, in one batch.
  void start() {
    const int n_e = std::max(d_ + 1, kMinExpensiveStart);
    int n_c = cheap_.initial_points > 0 ? cheap_.initial_points : kCheapStartFactor * default_initial_points(d_);
    n_c = std::max(n_c, n_e);
    if (options_.budget < n_e + cheap_.relative_cost * n_e) {
      throw ConfigError("budget", "budget is too small for a two-fidelity start: " + std::to_string(options_.budget) + " expensive evaluations, need at least " +
                                      std::to_string(n_e) + " plus " + std::to_string(n_e) + " cheap ones");
    }
    n_c = std::min(n_c, static_cast<int>((options_.budget - n_e) / cheap_.relative_cost));
    const Eigen::MatrixXd design = latin_hypercube(n_c, d_, options_.seed);
    std::vector<Eigen::VectorXd> pts;
    std::vector<Fidelity> fids;
    for (int i = 0; i < n_c; ++i) pts.push_back(design.row(i).transpose()), fids.push_back(Fidelity::cheap);
    for (int i : maximin_subset(design, n_e)) pts.push_back(design.row(i).transpose()), fids.push_back(Fidelity::expensive);
    add(pts, fids, cheap_.evaluate(pts, fids));
    if (expensive_.x.size() < 2 || cheap_data_.x.size() < 2) {
      throw SimulationError(std::to_string(failed()) + " of the " + std::to_string(pts.size()) + " start points failed, leaving " +
                            std::to_string(expensive_.x.size()) + " expensive and " + std::to_string(cheap_data_.x.size()) +
                            " cheap ones (2 of each are needed); the first failure: " +
                            (result_.failures.empty() ? std::string("none") : result_.failures.front()));
    }
    best_ = refit(0);
    record_history(pts.size());
  }

  // 2. Floors, surrogates and the incumbent; returns the incumbent's surrogate misfit.
  double refit(int iteration) {
    std::vector<bool> used_e, used_c;
    floor_e_ = pooled_variance({&expensive_.noise}, given_, &used_e);
    floor_c_ = pooled_variance({&cheap_data_.noise}, given_, &used_c);
    result_.noise_source = used_e[0] || used_c[0] ? "replicates" : "given";
    models_.clear();
    const Eigen::MatrixXd Xe = rows(expensive_.x, d_), Ye = rows(expensive_.y, m_);
    for (int i = 0; i < m_; ++i) {
      GpFitOptions o = options_.gp;
      o.seed = options_.gp.seed + kIterationSeedStride * static_cast<uint64_t>(iteration) + kOutputSeedStride * static_cast<uint64_t>(i);
      const Eigen::VectorXd ne = Eigen::VectorXd::Constant(Xe.rows(), floor_e_(i));
      if (!cheap_.measures[static_cast<size_t>(i)]) {
        GaussianProcess gp(Eigen::VectorXd::Zero(d_), Eigen::VectorXd::Ones(d_));
        gp.fit(Xe, Ye.col(i), ne, o);
        models_.emplace_back(std::move(gp));
        continue;
      }
      auto [Xc, yc] = cheap_rows(cheap_data_.x, cheap_data_.y, i);
      CoKriging ck(Eigen::VectorXd::Zero(d_), Eigen::VectorXd::Ones(d_));
      CoKrigingOptions co;
      co.gp = o;
      ck.fit(Xc, yc, Eigen::VectorXd::Constant(Xc.rows(), floor_c_(i)), Xe, Ye.col(i), ne, co);
      models_.emplace_back(std::move(ck));
    }
    double best = std::numeric_limits<double>::infinity();
    Eigen::VectorXd mean, sd;
    for (size_t k = 0; k < expensive_.x.size(); ++k) {
      predict_all(models_, expensive_.x[k], mean, sd);
      const double f = misfit_of(problem_, mean);
      if (f < best) best = f, incumbent_ = static_cast<int>(k);
    }
    return best;
  }

  // The cheap runs that measured output i (finite y).
  std::pair<Eigen::MatrixXd, Eigen::VectorXd> cheap_rows(const std::vector<Eigen::VectorXd>& x, const std::vector<Eigen::VectorXd>& y, int i) const {
    std::vector<Eigen::VectorXd> xs;
    std::vector<double> ys;
    for (size_t k = 0; k < x.size(); ++k) {
      if (std::isfinite(y[k](i))) xs.push_back(x[k]), ys.push_back(y[k](i));
    }
    return {rows(xs, d_), Eigen::Map<Eigen::VectorXd>(ys.data(), static_cast<Eigen::Index>(ys.size()))};
  }

  // 3. The shares of the expensive prediction's variance at u that a cheap and an expensive run
  // remove (header, step 3).
  std::pair<double, double> variance_shares(const std::vector<OutputSurrogate>& models, const Eigen::VectorXd& u) const {
    double total = 0.0, cheap = 0.0, expensive = 0.0;
    for (int i = 0; i < m_; ++i) {
      const double s = problem_.output_sigma.size() ? problem_.output_sigma(i) : 1.0;
      const double w = 1.0 / (s * s);
      const double v = models[static_cast<size_t>(i)].predict(u).variance;
      total += w * v;
      if (v > 0.0) expensive += w * v * v / (v + floor_e_(i));
      if (const CoKriging* ck = models[static_cast<size_t>(i)].cokriging()) {
        const double vc = ck->predict_cheap(u).variance;
        if (vc > 0.0) cheap += w * ck->rho() * ck->rho() * vc * vc / (vc + floor_c_(i));
      }
    }
    if (!(total > 0.0)) return {0.0, 0.0};
    return {cheap / total, expensive / total};
  }

  // The kriging believer's copy of the data: each chosen point is added at its predicted mean.
  struct Believer {
    std::vector<OutputSurrogate> models;
    FidelityData cheap, expensive;
  };

  void believe(Believer& b, const Eigen::VectorXd& u, Fidelity fidelity) const {
    Eigen::VectorXd mean, sd;
    predict_all(b.models, u, mean, sd);
    if (fidelity == Fidelity::cheap) {
      Eigen::VectorXd yc = Eigen::VectorXd::Constant(m_, std::nan(""));
      for (int i = 0; i < m_; ++i) {
        if (const CoKriging* ck = b.models[static_cast<size_t>(i)].cokriging()) yc(i) = ck->predict_cheap(u).mean;
      }
      b.cheap.x.push_back(u);
      b.cheap.y.push_back(yc);
    } else {
      b.expensive.x.push_back(u);
      b.expensive.y.push_back(mean);
    }
    const Eigen::MatrixXd Xe = rows(b.expensive.x, d_), Ye = rows(b.expensive.y, m_);
    for (int i = 0; i < m_; ++i) {
      const Eigen::VectorXd ne = Eigen::VectorXd::Constant(Xe.rows(), floor_e_(i));
      OutputSurrogate& s = b.models[static_cast<size_t>(i)];
      if (CoKriging* ck = s.cokriging()) {
        auto [Xc, yc] = cheap_rows(b.cheap.x, b.cheap.y, i);
        ck->condition(Xc, yc, Eigen::VectorXd::Constant(Xc.rows(), floor_c_(i)), Xe, Ye.col(i), ne);
      } else if (fidelity == Fidelity::expensive) {
        s.gp()->condition(Xe, Ye.col(i), ne);
      }
    }
  }

  // One batch point: the EI maximiser (or an exploration point), at the fidelity worth more per
  // cost; false when nothing is left to request within `left`.
  bool choose(Believer& b, std::vector<Eigen::VectorXd>& tried_e, std::vector<Eigen::VectorXd>& tried_c, double left, Eigen::VectorXd& u,
              Fidelity& fidelity) {
    const Predictor predictor = [&b](const Eigen::VectorXd& x, Eigen::VectorXd& mean, Eigen::VectorXd& sd) { predict_all(b.models, x, mean, sd); };
    double value = 0.0;
    std::tie(u, value) = maximise_expected_improvement(problem_, predictor, mc_, best_, incumbent_point());
    auto can_expensive = [&] { return left >= 1.0 && distance_to(tried_e, u) >= kMinSeparation; };
    auto can_cheap = [&] { return left >= cheap_.relative_cost && distance_to(tried_c, u) >= kMinSeparation; };
    if (!(value > kNegligibleImprovement * std::max(1.0, std::abs(best_))) || (!can_expensive() && !can_cheap())) {
      std::vector<Eigen::VectorXd> known = tried_e;
      known.insert(known.end(), tried_c.begin(), tried_c.end());
      u = exploration_point(problem_, predictor, known, rng_);
    }
    const bool e_ok = can_expensive(), c_ok = can_cheap();
    if (!e_ok && !c_ok) return false;
    const auto [share_cheap, share_expensive] = variance_shares(b.models, u);
    const bool cheap = c_ok && (!e_ok || share_cheap / cheap_.relative_cost > share_expensive);
    fidelity = cheap ? Fidelity::cheap : Fidelity::expensive;
    (cheap ? tried_c : tried_e).push_back(u);
    return true;
  }

  // One iteration: a batch chosen by the believer, evaluated, the surrogates refitted.
  void iteration(double remaining) {
    ++iteration_;
    Believer b{models_, cheap_data_, expensive_};
    std::vector<Eigen::VectorXd> tried_e = expensive_.x, tried_c = cheap_data_.x;
    tried_e.insert(tried_e.end(), failed_x_.begin(), failed_x_.end());
    tried_c.insert(tried_c.end(), failed_x_.begin(), failed_x_.end());
    std::vector<Eigen::VectorXd> pts;
    std::vector<Fidelity> fids;
    double left = remaining;
    for (int j = 0; j < options_.batch_size; ++j) {
      Eigen::VectorXd u;
      Fidelity f = Fidelity::expensive;
      if (!choose(b, tried_e, tried_c, left, u, f)) break;
      // An expensive point is run at the cheap fidelity too where it has no cheap run (nested
      // designs): the discrepancy GP then sees the cheap value at its point, not the cheap
      // surrogate's guess with its variance, which would keep the prediction there from being
      // confident however well the expensive run matches.
      if (f == Fidelity::expensive && left >= 1.0 + cheap_.relative_cost && distance_to(tried_c, u) >= kMinSeparation) {
        pts.push_back(u);
        fids.push_back(Fidelity::cheap);
        tried_c.push_back(u);
        left -= cheap_.relative_cost;
        believe(b, u, Fidelity::cheap);
      }
      pts.push_back(u);
      fids.push_back(f);
      left -= f == Fidelity::cheap ? cheap_.relative_cost : 1.0;
      if (j + 1 < options_.batch_size) believe(b, u, f);
    }
    if (pts.empty()) {
      result_.stop_reason = "budget";
      return;
    }
    add(pts, fids, cheap_.evaluate(pts, fids));
    best_ = refit(iteration_);
    record_history(pts.size());
    if (std::find(fids.begin(), fids.end(), Fidelity::expensive) == fids.end()) return;
    const double tolerance = options_.stall_tolerance * std::abs(stall_reference_) + noise_scatter();
    if (best_ < stall_reference_ - tolerance) {
      stall_reference_ = best_;
      stalled_ = 0;
    } else if (++stalled_ >= options_.stall_iterations) {
      result_.stop_reason = "stalled";
    }
  }

  const Eigen::VectorXd& incumbent_point() const { return expensive_.x[static_cast<size_t>(incumbent_)]; }

  double noise_scatter() const {
    const Eigen::VectorXd sd = floor_e_.cwiseSqrt();
    if (sd.isZero()) return 0.0;
    if (!problem_.misfit) return sd(0);
    return mc_.misfit_moments(expensive_.y[static_cast<size_t>(incumbent_)], sd, problem_.misfit).second;
  }

  // 4. Converged at the (expensive) incumbent.
  bool converged() const {
    Eigen::VectorXd mean, sd;
    predict_all(models_, incumbent_point(), mean, sd);
    return confident_converged(problem_, options_, floor_e_, expensive_.misfit[static_cast<size_t>(incumbent_)], sd);
  }

  void record_history(size_t count) {
    for (size_t k = 0; k < count; ++k) result_.best_history.push_back(expensive_.misfit[static_cast<size_t>(incumbent_)]);
  }

  bool report() const {
    if (!options_.progress) return true;
    LoopState st;
    st.evaluations = static_cast<int>(expensive_.x.size() + cheap_data_.x.size()) + failed();
    st.budget = options_.budget;
    st.iteration = iteration_;
    st.best_misfit = expensive_.misfit[static_cast<size_t>(incumbent_)];
    return options_.progress(st);
  }

  LoopResult finish() {
    result_.points = rows(expensive_.x, d_);
    result_.outputs = rows(expensive_.y, m_);
    result_.misfits = Eigen::Map<Eigen::VectorXd>(expensive_.misfit.data(), static_cast<Eigen::Index>(expensive_.misfit.size()));
    result_.replicate.assign(expensive_.x.size(), false);
    result_.failed_points = rows(failed_x_, d_);
    result_.incumbent = incumbent_;
    result_.surrogates = std::move(models_);
    result_.iterations = iteration_;
    result_.noise_variance = floor_e_;
    result_.cheap_points = rows(cheap_data_.x, d_);
    result_.cheap_outputs = rows(cheap_data_.y, m_);
    result_.cheap_noise_variance = floor_c_;
    result_.cheap_failed = static_cast<int>(failed_c_);
    result_.cost_spent = cost_spent();
    return std::move(result_);
  }

  const LoopProblem& problem_;
  const LoopOptions& options_;
  const CheapFidelity& cheap_;
  const int d_, m_;
  SeededRandom rng_;
  MonteCarloImprovement mc_;
  const Eigen::VectorXd given_;
  FidelityData expensive_, cheap_data_;
  std::vector<Eigen::VectorXd> failed_x_;
  size_t failed_e_ = 0, failed_c_ = 0;
  LoopResult result_;
  std::vector<OutputSurrogate> models_;
  Eigen::VectorXd floor_e_, floor_c_;
  int incumbent_ = 0;
  double best_ = 0.0;
  double stall_reference_ = 0.0;
  int stalled_ = 0, iteration_ = 0;
};

}  // namespace

LoopResult run_two_fidelity_loop(const LoopProblem& problem, const LoopOptions& options) { return TwoFidelityLoop(problem, options).run(); }

}  // namespace regocal::detail
