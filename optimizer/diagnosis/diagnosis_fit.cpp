// The numerics every stage of a diagnosis uses: DEM predictions over the seeds through the effect
// layer, whitening by sigma_total, the exact profile of observation-effect parameters, the local
// Gauss-Newton polish on the real predictions, and a refit through calibrate().
#include <algorithm>
#include <cmath>
#include <limits>

#include "optimizer/diagnosis/diagnosis_run.hpp"
#include "optimizer/nlopt_search.hpp"

namespace regocal::detail {

std::vector<ObsTarget> Diagnosis::obs_targets(const DiagnosisSpec& spec) {
  std::vector<ObsTarget> t;
  for (size_t i = 0; i < spec.job.targets.size(); ++i) t.push_back({spec.job.targets[i].experiment, spec.job.targets[i].field, spec.targets[i]});
  for (const auto& p : spec.probes) t.push_back({p.target.experiment, p.target.field, p.info});
  return t;
}

void Diagnosis::count_stage_runs() {
  const int requested = layer_.evaluations - counted_evaluations_, cached = layer_.cached - counted_cached_;
  counted_evaluations_ = layer_.evaluations;
  counted_cached_ = layer_.cached;
  if (requested == 0) return;
  const std::string stage = stage_.stage.empty() ? "other" : stage_.stage;
  auto it = std::find_if(runs_by_stage_.begin(), runs_by_stage_.end(), [&](const auto& r) { return r.stage == stage; });
  if (it == runs_by_stage_.end()) it = runs_by_stage_.insert(runs_by_stage_.end(), {stage, 0, 0});
  it->requested += requested;
  it->simulated += requested - cached;
}

void Diagnosis::progress(const std::string& stage, const std::string& message, int predictions) {
  count_stage_runs();  // what the stage that ends ran
  const int runs_per_prediction = static_cast<int>(target_experiments(spec_.job).size() * seeds_.size());
  stage_ = {stage, message, "", predictions * runs_per_prediction, layer_.evaluations};
  report_stage(-1.0, true);
}

void Diagnosis::report_stage(double calibration_seconds_left, bool stage_start) {
  if (options_.cancel && options_.cancel->load()) throw SimulationError("diagnosis cancelled");
  if (!options_.progress) return;
  DiagnosisProgress p{stage_.stage, stage_.detail.empty() ? stage_.message : stage_.message + " [" + stage_.detail + "]",
                      layer_.evaluations, layer_.cached};
  p.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  p.stage_seconds_left = calibration_seconds_left;
  p.stage_start = stage_start;
  if (stage_.runs_planned > 0) {
    p.stage_runs_planned = stage_.runs_planned;
    p.stage_runs_done = std::min(stage_.runs_planned, layer_.evaluations - stage_.evaluations_at_start);
    if (simulated_runs_ > 0) p.stage_seconds_left = (p.stage_runs_planned - p.stage_runs_done) * simulated_s_ / simulated_runs_;
  }
  options_.progress(p);
}

json Diagnosis::diag_block(const std::string& id, const EffectValues& values) const {
  json b = {{"_experiment", id}};
  for (const auto& [name, p] : values) {
    const Effect* e = layer_.effect(name);
    json o = json::object();
    for (size_t k = 0; k < p.size(); ++k) o[e->parameters[k].name] = p[k];
    b[name] = o;
  }
  return b;
}

// The calibrations of a diagnosis (the base model, every refit) run without a check evaluation:
// the diagnosis predicts the optimum over its own seeds.
CalibrationOptions Diagnosis::calibration_options() {
  CalibrationOptions co;
  co.threads = options_.threads;
  co.cancel = options_.cancel;
  co.check_evaluation = false;
  co.progress = [this](const CalibrationProgress& p) {
    if (p.stage == "done") return;
    stage_.detail = "its " + p.stage + ": " + std::to_string(p.evaluations) + " of " + std::to_string(p.budget) + " evaluations";
    report_stage(p.seconds_left);
  };
  return co;
}

Prediction Diagnosis::predict(const std::vector<double>& theta, const EffectValues& values) {
  std::vector<json> configs;
  std::vector<std::string> ids;
  for (const auto& id : target_experiments(spec_.job)) {
    for (long s : seeds_) {
      json c = experiment_config(spec_.job, id, theta);
      apply_override(c, spec_.job.noise_seed_key, json(s));
      c[kBlock] = diag_block(id, values);
      configs.push_back(c);
      ids.push_back(id);
    }
  }
  RunContext ctx;
  ctx.threads = options_.threads;
  ctx.cancel = options_.cancel;
  const int simulated_before = layer_.evaluations - layer_.cached;
  const auto start = std::chrono::steady_clock::now();
  auto evs = layer_.evaluate_batch(configs, ctx);
  if (const int simulated = layer_.evaluations - layer_.cached - simulated_before; simulated > 0) {
    simulated_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    simulated_runs_ += simulated;
  }
  report_stage();
  Prediction p;
  for (size_t k = 0; k < evs.size(); ++k) p.results[ids[k]].push_back(evs[k].result);
  p.mean = observe_all(p.results, values, &p.sd);
  return p;
}

Eigen::VectorXd Diagnosis::observe_all(const Results& results, const EffectValues& values, Eigen::VectorXd* sd) const {
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m_));
  if (sd) *sd = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m_));
  for (size_t i = 0; i < m_; ++i) {
    const std::string& exp = i < n_ ? spec_.job.targets[i].experiment : spec_.probes[i - n_].target.experiment;
    const auto& rs = results.at(exp);
    std::vector<double> v;
    for (const auto& r : rs) v.push_back(layer_.observe(i, r, values));
    double mu = 0;
    for (double x : v) mu += x;
    mu /= static_cast<double>(v.size());
    double var = 0;
    for (double x : v) var += (x - mu) * (x - mu);
    var /= std::max<double>(1.0, static_cast<double>(v.size()) - 1.0);
    mean(static_cast<Eigen::Index>(i)) = mu;
    if (sd) (*sd)(static_cast<Eigen::Index>(i)) = std::sqrt(var);
  }
  return mean;
}

Eigen::VectorXd Diagnosis::sigma_total(size_t rows) const {
  Eigen::VectorXd s(static_cast<Eigen::Index>(rows));
  for (size_t i = 0; i < rows; ++i) {
    auto k = static_cast<Eigen::Index>(i);
    double meas = i < n_ ? sigma_meas_(k) : spec_.probes[i - n_].target.sigma;
    double seed = seed_sd_(k) / std::sqrt(static_cast<double>(seeds_.size()));
    double sur = i < n_ ? sigma_sur_(k) : 0.0;
    s(k) = std::sqrt(meas * meas + seed * seed + sur * sur);
  }
  return s;
}

Eigen::VectorXd Diagnosis::whiten(const Eigen::VectorXd& mean) const {
  Eigen::VectorXd z(static_cast<Eigen::Index>(n_));
  for (size_t i = 0; i < n_; ++i) {
    auto k = static_cast<Eigen::Index>(i);
    z(k) = (measured_(k) - mean(k)) / sig_(k);
  }
  return z;
}

Eigen::VectorXd Diagnosis::residual(const Prediction& p, const EffectValues& values, const std::vector<size_t>& rows) const {
  Eigen::VectorXd z = whiten(observe_all(p.results, values));
  Eigen::VectorXd r(static_cast<Eigen::Index>(rows.size()));
  for (size_t i = 0; i < rows.size(); ++i) r(static_cast<Eigen::Index>(i)) = z(static_cast<Eigen::Index>(rows[i]));
  return r;
}

std::vector<ObsSlot> Diagnosis::obs_slots(const std::vector<std::string>& effects) const {
  std::vector<ObsSlot> slots;
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    if (e->level != "observation") continue;
    for (size_t k = 0; k < e->parameters.size(); ++k) slots.push_back({name, k, &e->parameters[k]});
  }
  return slots;
}

std::vector<size_t> Diagnosis::indices(const std::vector<std::string>& names) const {
  std::vector<size_t> out;
  for (const auto& n : names) {
    for (size_t i = 0; i < n_; ++i) if (spec_.job.targets[i].name == n) out.push_back(i);
  }
  return out;
}

double Diagnosis::chi2_of(const Eigen::VectorXd& z, const std::vector<size_t>& rows) const {
  double c = 0;
  for (size_t i : rows) c += z(static_cast<Eigen::Index>(i)) * z(static_cast<Eigen::Index>(i));
  return c;
}

std::vector<size_t> Diagnosis::all_targets() const {
  std::vector<size_t> all(n_);
  for (size_t i = 0; i < n_; ++i) all[i] = i;
  return all;
}

// Observation-effect parameters act on stored results only: their optimum at a given prediction is
// found exactly (bounded BOBYQA over their unit coordinates, shape parameters started at 3 points of
// their range), with no DEM run.
void Diagnosis::profile_observation(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows) const {
  q.chi2 = residual(q.pred, q.values, rows).squaredNorm();
  const std::vector<ObsSlot> slots = obs_slots(effects);
  if (slots.empty()) return;
  const unsigned d = static_cast<unsigned>(slots.size());
  auto values_at = [&](const std::vector<double>& u) {
    EffectValues v = q.values;
    for (size_t s = 0; s < slots.size(); ++s) v[slots[s].effect][slots[s].k] = effect_from_unit(*slots[s].p, std::clamp(u[s], 0.0, 1.0));
    return v;
  };
  const NloptObjective f = [&](const std::vector<double>& u, std::vector<double>&) {
    return residual(q.pred, values_at(u), rows).squaredNorm();
  };
  std::vector<double> u0(d);
  for (size_t s = 0; s < slots.size(); ++s) u0[s] = std::clamp(effect_to_unit(*slots[s].p, q.values.at(slots[s].effect)[slots[s].k]), 0.0, 1.0);
  std::vector<std::vector<double>> starts = {u0};
  for (double g : {0.15, 0.5, 0.85}) {
    std::vector<double> u = u0;
    bool any = false;
    for (size_t s = 0; s < slots.size(); ++s) {
      if (slots[s].p->shape) u[s] = g, any = true;
      else u[s] = std::max(u[s], 0.05);  // off the null, where a shape parameter has no gradient
    }
    if (any) starts.push_back(u);
  }
  NloptSearch search = unit_box_search(nlopt::LN_BOBYQA, d);
  search.xtol_abs = 1e-7;
  search.max_evaluations = static_cast<int>(300 * d);
  search.reevaluate_after_stop = true;  // roundoff-limited: the point reached is still a valid point
  double best = q.chi2;
  std::vector<double> ub;
  for (auto u : starts) {
    const double v = run_nlopt(search, f, u).value;
    if (v < best) best = v, ub = u;
  }
  if (ub.empty()) return;
  q.values = values_at(ub), q.chi2 = best;
  // The prediction's means and seed sds read the stored results through the new values, so that
  // whatever reads q.pred later (the gap map after the selection, the held-out errors) sees the
  // fitted model, not the one before this profile.
  q.pred.mean = observe_all(q.pred.results, q.values, &q.pred.sd);
}

namespace {

// The unit coordinates of a polish: DEM-level ones first (base parameters, engine effects: moving
// them costs a prediction), then the observation parameters (profiled on stored results).
class PolishCoordinates {
 public:
  using Coord = FitJacobian::Coordinate;
  PolishCoordinates(const JobSpec& job, const EffectLayer& layer, std::vector<Coord> coords, std::vector<ObsSlot> slots)
      : job_(job), layer_(layer), coords_(std::move(coords)), slots_(std::move(slots)) {}

  size_t dem_level() const { return coords_.size(); }
  size_t size() const { return coords_.size() + slots_.size(); }
  const Coord& dem_coordinate(size_t c) const { return coords_[c]; }
  // Every coordinate, the observation slots as parameters of their effects.
  std::vector<Coord> all() const {
    std::vector<Coord> out = coords_;
    for (const auto& s : slots_) out.push_back({-1, s.effect, s.k});
    return out;
  }

  template <typename P>
  double get(const P& p, size_t c) const {
    const size_t nd = coords_.size();
    if (c >= nd) {
      const auto& s = slots_[c - nd];
      return effect_to_unit(*s.p, p.values.at(s.effect)[s.k]);
    }
    const Coord& x = coords_[c];
    if (x.base >= 0) return to_unit(job_.parameters[static_cast<size_t>(x.base)], p.theta[static_cast<size_t>(x.base)]);
    return effect_to_unit(layer_.effect(x.effect)->parameters[x.k], p.values.at(x.effect)[x.k]);
  }

  template <typename P>
  void set(P& p, size_t c, double u) const {
    const size_t nd = coords_.size();
    u = std::clamp(u, 0.0, 1.0);
    if (c >= nd) {
      const auto& s = slots_[c - nd];
      p.values[s.effect][s.k] = effect_from_unit(*s.p, u);
      return;
    }
    const Coord& x = coords_[c];
    if (x.base >= 0) p.theta[static_cast<size_t>(x.base)] = from_unit(job_.parameters[static_cast<size_t>(x.base)], u);
    else p.values[x.effect][x.k] = effect_from_unit(layer_.effect(x.effect)->parameters[x.k], u);
  }

 private:
  const JobSpec& job_;
  const EffectLayer& layer_;
  std::vector<Coord> coords_;
  std::vector<ObsSlot> slots_;
};

// The bounded linear least-squares step of the polish: min |r0 + A dx|^2 + 1e-6 |dx|^2 over
// u0 + dx in the unit box (the small damping picks the shortest step along directions A does not
// see), and |dx_c| <= max_step_c where max_step is given (0 freezes a coordinate).
Eigen::VectorXd bounded_gauss_newton_step(const Eigen::MatrixXd& A, const Eigen::VectorXd& r0, const Eigen::VectorXd& u0,
                                          const Eigen::VectorXd& max_step = Eigen::VectorXd()) {
  const size_t d = static_cast<size_t>(u0.size());
  std::vector<double> x(d, 0.0), lo(d), hi(d);
  for (size_t c = 0; c < d; ++c) {
    const auto k = static_cast<Eigen::Index>(c);
    lo[c] = -u0(k), hi[c] = 1.0 - u0(k);
    if (max_step.size() == u0.size()) lo[c] = std::max(lo[c], -max_step(k)), hi[c] = std::min(hi[c], max_step(k));
  }
  const NloptObjective q2 = [&](const std::vector<double>& xv, std::vector<double>& g) {
    Eigen::Map<const Eigen::VectorXd> dxv(xv.data(), static_cast<Eigen::Index>(d));
    Eigen::VectorXd rr = r0 + A * dxv;
    if (!g.empty()) Eigen::Map<Eigen::VectorXd>(g.data(), static_cast<Eigen::Index>(d)) = 2.0 * (A.transpose() * rr + 1e-6 * dxv);
    return rr.squaredNorm() + 1e-6 * dxv.squaredNorm();
  };
  NloptSearch lin;
  lin.algorithm = nlopt::LD_LBFGS;
  lin.lower = lo;
  lin.upper = hi;
  lin.ftol_abs = 1e-10;
  lin.max_evaluations = 2000;
  run_nlopt(lin, q2, x);  // roundoff-limited: x holds the best point reached
  return Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(d));
}

}  // namespace

Eigen::VectorXd gauss_newton_unit_variances(const Eigen::MatrixXd& J) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(J.transpose() * J);
  const Eigen::VectorXd lam = eig.eigenvalues();
  const Eigen::MatrixXd V = eig.eigenvectors();
  const double floor = 1e-10 * std::max(lam.maxCoeff(), 1e-300);
  Eigen::VectorXd out(J.cols());
  for (Eigen::Index j = 0; j < J.cols(); ++j) {
    double var = 0;
    for (Eigen::Index k = 0; k < lam.size(); ++k) {
      const double v2 = V(j, k) * V(j, k);
      if (lam(k) <= floor) {
        if (v2 > 1e-6) var = std::numeric_limits<double>::infinity();
      } else {
        var += v2 / lam(k);
      }
    }
    out(j) = var;
  }
  return out;
}

LocalStep choose_local_step(double chi2_start, const std::function<double(double)>& chord, const std::function<double(double)>& dem_free) {
  constexpr double kLengths[] = {1.0, 0.5, 0.25};
  auto first_below = [&](const std::function<double(double)>& chi2_at, double bar) {
    for (double t : kLengths) {
      if (const double c = chi2_at(t); c < bar - 1e-6) return LocalStep{LocalStep::kNone, t, c};
    }
    return LocalStep{LocalStep::kNone, 0.0, bar};
  };
  LocalStep free_step;
  if (dem_free) free_step = first_below(dem_free, chi2_start);
  const bool have_free = free_step.length > 0;
  LocalStep out = first_below(chord, have_free ? free_step.chi2 : chi2_start);
  if (out.length > 0) {
    out.kind = LocalStep::kChord;
    return out;
  }
  if (have_free) {
    free_step.kind = LocalStep::kDemFree;
    return free_step;
  }
  return LocalStep{LocalStep::kNone, 0.0, chi2_start};
}

bool Diagnosis::is_linear(int base) const {
  const std::string& name = spec_.job.parameters[static_cast<size_t>(base)].name;
  return std::any_of(spec_.linear.begin(), spec_.linear.end(), [&](const LinearParameter& l) { return l.name == name; });
}

Eigen::VectorXd Diagnosis::stored_column(int base, const std::string& effect, size_t k, const std::vector<size_t>& rows) const {
  const auto R = static_cast<Eigen::Index>(rows.size());
  auto take = [&](const Eigen::MatrixXd& J, Eigen::Index col) {
    Eigen::VectorXd c(R);
    for (Eigen::Index i = 0; i < R; ++i) c(i) = -J(static_cast<Eigen::Index>(rows[static_cast<size_t>(i)]), col);
    return c;  // the prediction's derivative, whitened; the residual's is its negative
  };
  if (base >= 0) return jt_.cols() > base ? take(jt_, base) : Eigen::VectorXd();
  for (size_t e = 0; e < spec_.effects.size() && e < sigs_.size(); ++e) {
    if (spec_.effects[e].name != effect) continue;
    for (size_t a = 0; a < sigs_[e].amplitudes.size(); ++a) {
      if (sigs_[e].amplitudes[a] == k) return take(sigs_[e].J, static_cast<Eigen::Index>(a));
    }
  }
  return Eigen::VectorXd();
}

// Local polish on the real predictions: Gauss-Newton (chord) steps from a Jacobian at the start,
// over the DEM-level coordinates (base parameters, engine effects) jointly with the observation
// parameters, each step bounded to the unit box and accepted only when the predicted chi-square
// falls (else halved twice), in a local fit only when it also beats the DEM-free step
// (choose_local_step); observation parameters re-profiled at every point. The DEM-level
// columns are finite differences at the start ("calibration" refits) or the stored common-seed
// columns of the incumbent ("local"); the observation columns are always differences on stored
// results (no DEM run).
void Diagnosis::polish(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows, FitJacobian* jacobian) {
  profile_observation(q, effects, rows);
  if (spec_.polish_steps <= 0 && !jacobian) return;
  std::vector<PolishCoordinates::Coord> coords;
  for (int j = 0; j < searched_; ++j) coords.push_back({j, "", 0});
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    if (e->level == "engine") for (size_t k = 0; k < e->parameters.size(); ++k) coords.push_back({-1, name, k});
  }
  const PolishCoordinates u_of(spec_.job, layer_, std::move(coords), obs_slots(effects));
  const size_t nd = u_of.dem_level(), d = u_of.size();
  const auto R = static_cast<Eigen::Index>(rows.size());
  // d residual / d unit coordinate at q; a DEM-level column costs a prediction unless stored.
  auto jacobian_at = [&](const Point& at, const Eigen::VectorXd& r_at, bool use_stored) {
    Eigen::MatrixXd A(R, static_cast<Eigen::Index>(d));
    for (size_t c = 0; c < d; ++c) {
      if (c < nd && use_stored) {
        const auto& x = u_of.dem_coordinate(c);
        if (Eigen::VectorXd col = stored_column(x.base, x.effect, x.k, rows); col.size() == R) {
          A.col(static_cast<Eigen::Index>(c)) = col;
          continue;
        }
      }
      const double u = u_of.get(at, c);
      const double h = c < nd ? (u + 0.05 <= 1.0 ? 0.05 : -0.05) : (u + 0.02 <= 1.0 ? 0.02 : -0.02);
      Point p = at;
      u_of.set(p, c, u + h);
      if (c < nd) p.pred = predict(p.theta, p.values);
      A.col(static_cast<Eigen::Index>(c)) = (residual(c < nd ? p.pred : at.pred, p.values, rows) - r_at) / h;
    }
    return A;
  };
  // Planned: one prediction per DEM-level coordinate without a stored column, then at most three per step.
  int unstored = 0;
  for (size_t c = 0; c < nd; ++c) {
    const auto& x = u_of.dem_coordinate(c);
    if (!local_refits() || stored_column(x.base, x.effect, x.k, rows).size() != R) ++unstored;
  }
  progress("polish", effects.empty() ? std::string("base model") : effects.back(), unstored + 3 * spec_.polish_steps);
  Eigen::VectorXd r0 = residual(q.pred, q.values, rows);
  const Eigen::MatrixXd A = jacobian_at(q, r0, local_refits());
  // Per coordinate, the largest step of a local fit, and the same with every coordinate whose
  // prediction runs the DEM frozen.
  Eigen::VectorXd trust = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(d), 1.0), free_only = trust;
  for (size_t c = 0; c < nd; ++c) {
    const auto& x = u_of.dem_coordinate(c);
    trust(static_cast<Eigen::Index>(c)) = kLocalTrust;
    if (x.base < 0 || !is_linear(x.base)) free_only(static_cast<Eigen::Index>(c)) = 0.0;
  }
  // The point u0 + t dx, predicted and profiled; kept by length, so the step taken is not rerun.
  auto step_to = [&](const Eigen::VectorXd& dx, std::map<double, Point>& tried) {
    return [&, dx](double t) {
      Point p = q;
      for (size_t c = 0; c < d; ++c) u_of.set(p, c, u_of.get(q, c) + t * dx(static_cast<Eigen::Index>(c)));
      p.pred = predict(p.theta, p.values);
      profile_observation(p, effects, rows);
      const double chi2 = p.chi2;
      tried[t] = std::move(p);
      return chi2;
    };
  };
  // A local fit's DEM-costing coordinates are frozen after the DEM refused a step of them, and
  // from the start once kChordRefusalsToHold fits of this diagnosis had a chord step refused at
  // every length.
  bool frozen = local_refits() && !chord_held_from_.empty();
  for (int step = 0; step < spec_.polish_steps; ++step) {
    Eigen::VectorXd u0(static_cast<Eigen::Index>(d));
    for (size_t c = 0; c < d; ++c) u0(static_cast<Eigen::Index>(c)) = u_of.get(q, c);
    // A local fit trusts its chord Jacobian only within kLocalTrust of the DEM-level coordinates
    // (a few of its finite-difference steps); the observation coordinates are exact.
    const Eigen::VectorXd dx = bounded_gauss_newton_step(A, r0, u0, !local_refits() ? Eigen::VectorXd() : frozen ? free_only : trust);
    if (dx.norm() < 1e-6) break;
    // A local fit stops where its linear model promises less than 0.1 of chi-square: a prediction
    // per step is its whole cost, and such a step cannot change a verdict.
    if (local_refits() && r0.squaredNorm() - (r0 + A * dx).squaredNorm() < 0.1) break;
    // Unless held, a local fit's chord step must beat the DEM-free step (choose_local_step).
    std::map<double, Point> chord_points, free_points;
    std::function<double(double)> dem_free;
    if (local_refits() && !frozen) {
      const Eigen::VectorXd dx_free = bounded_gauss_newton_step(A, r0, u0, free_only);
      if (dx_free.norm() >= 1e-6) dem_free = step_to(dx_free, free_points);
    }
    const LocalStep taken = choose_local_step(q.chi2, step_to(dx, chord_points), dem_free);
    // When the chord is refused (on the real heaps a friction step the linear model likes moves
    // h/r the other way), the fit goes on with the DEM-free step, if any. The chord Jacobian would
    // propose the refused direction again, so the DEM-costing coordinates stay frozen for the rest
    // of this fit.
    if (taken.kind != LocalStep::kChord && local_refits() && !frozen) {
      frozen = true;
      bool dem_step = false;  // the refused step moved a coordinate whose prediction runs the DEM
      for (size_t c = 0; c < nd; ++c) dem_step = dem_step || (free_only(static_cast<Eigen::Index>(c)) == 0.0 && std::abs(dx(static_cast<Eigen::Index>(c))) > 1e-9);
      if (dem_step && ++chord_refusals_ == kChordRefusalsToHold) {
        chord_held_from_ = stage_.stage + ": " + (effects.empty() ? std::string("base model") : effects.back());
      }
    }
    if (taken.kind == LocalStep::kNone) break;
    q = std::move((taken.kind == LocalStep::kChord ? chord_points : free_points).at(taken.length));
    r0 = residual(q.pred, q.values, rows);
  }
  if (jacobian) {
    // At the polished point: the stored DEM-level columns again (a chord), the observation ones anew.
    jacobian->coordinates = u_of.all();
    jacobian->A = jacobian_at(q, residual(q.pred, q.values, rows), true);
  }
}

namespace {

// The calibration job of a refit: the fit targets read from the effect layer's "_obs" fields with
// sigma_total, and every effect parameter a searched parameter of every target experiment; the
// effects start at their null values (returned in null_values).
JobSpec refit_job(const DiagnosisSpec& spec, const EffectLayer& layer, const std::vector<std::string>& effects,
                  const std::vector<size_t>& fit_targets, const Eigen::VectorXd& sig, EffectValues& null_values) {
  JobSpec job = spec.job;
  job.targets.clear();
  for (size_t i : fit_targets) {
    TargetSpec t = spec.job.targets[i];
    t.field = "_obs." + obs_key(i);
    t.sigma = sig(static_cast<Eigen::Index>(i));  // the full sigma_total, as in the gap map
    job.targets.push_back(t);
  }
  auto exps = target_experiments(spec.job);
  for (const auto& name : effects) {
    const Effect* e = layer.effect(name);
    std::vector<double> p;
    for (const auto& ep : e->parameters) {
      p.push_back(ep.null_value);
      ParameterSpec ps;
      ps.name = name + "." + ep.name;
      ps.unit = ep.unit;
      ps.lower = ep.lower, ps.upper = ep.upper, ps.log_scale = ep.log_scale;
      for (const auto& id : exps) ps.keys.push_back({id, std::string(kBlock) + "." + name + "." + ep.name});
      job.parameters.push_back(ps);
    }
    null_values[name] = p;
  }
  // Each effect parameter buys 10 evaluations per experiment on top of the job's budget.
  const int k_extra = static_cast<int>(job.parameters.size() - spec.job.parameters.size());
  job.budget = spec.refit_budget > 0 ? spec.refit_budget : spec.job.budget + 10 * k_extra * static_cast<int>(exps.size());
  job.noise_seeds = 0;
  return job;
}

// The base parameters and effect values a refit's calibration found (spec order, then effects).
void read_refit(const CalibrationResult& r, size_t base_parameters, const EffectLayer& layer, const std::vector<std::string>& effects,
                FitOutcome& out) {
  for (size_t k = 0; k < base_parameters; ++k) {
    out.theta.push_back(r.parameters[k].value);
    out.base_fits.push_back({r.parameters[k].name, r.parameters[k].unit, r.parameters[k].value, r.parameters[k].stderr_, r.parameters[k].at_bound});
  }
  size_t k = base_parameters;
  for (const auto& name : effects) {
    const Effect* e = layer.effect(name);
    std::vector<double> p;
    for (const auto& ep : e->parameters) {
      const auto& est = r.parameters[k++];
      p.push_back(est.value);
      out.effect_fits.push_back({est.name, est.unit, est.value, est.stderr_, est.at_bound && !ep.shape});
    }
    out.effects[name] = p;
  }
}

}  // namespace

double physical_stderr(double unit_variance, double u0, const std::function<double(double)>& from_unit) {
  const double du = u0 + 1e-4 <= 1.0 ? 1e-4 : -1e-4;
  const double slope = std::abs(from_unit(u0 + du) - from_unit(u0)) / std::abs(du);
  return std::sqrt(unit_variance) * slope;
}

// An engine effect's response is linear only near its null, and the base parameters' is only
// near the incumbent: where a base parameter saturates (sliding friction on eq 4.1's flat top, the
// quick heap of the real data 12 deg short of the lab's angle), the linear model says an effect
// the base parameters imitate near the null (rolling resistance: absorbed 0.999 on LHS-1) cannot
// help, while the DEM at a larger amplitude closes much of the gap. So each engine effect still
// at its null is also run at 1/4, 1/2 and all of the way from its null to the far end of its
// range (one prediction each), the base parameters moved by the linear model at each; the best by
// that model is confirmed by one more prediction and becomes the polish's start when its
// chi-square is lower.
void Diagnosis::scan_new_amplitudes(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows) {
  const auto R = static_cast<Eigen::Index>(rows.size());
  Eigen::MatrixXd A_base(R, searched_);
  for (int j = 0; j < searched_; ++j) A_base.col(j) = stored_column(j, "", 0, rows);
  auto unit_base = [&](const Point& p) {
    Eigen::VectorXd u(searched_);
    for (int j = 0; j < searched_; ++j) u(j) = to_unit(spec_.job.parameters[static_cast<size_t>(j)], p.theta[static_cast<size_t>(j)]);
    return u;
  };
  profile_observation(q, effects, rows);
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    if (e->level != "engine") continue;
    for (size_t k = 0; k < e->parameters.size(); ++k) {
      const auto& ep = e->parameters[k];
      if (ep.shape || q.values.at(name)[k] != ep.null_value) continue;
      const double u_null = effect_to_unit(ep, ep.null_value), u_far = u_null <= 0.5 ? 1.0 : 0.0;
      progress("scan", name + "." + ep.name, 4);
      const Eigen::VectorXd u_base = unit_base(q);
      // Once the DEM refused a chord step at every length (polish), only the linear parameters move.
      Eigen::VectorXd base_trust = Eigen::VectorXd::Constant(searched_, kLocalTrust);
      for (int j = 0; j < searched_ && !chord_held_from_.empty(); ++j) {
        if (!is_linear(j)) base_trust(j) = 0.0;
      }
      Point best;
      double best_predicted = q.chi2;
      for (double f : {0.25, 0.5, 1.0}) {
        Point p = q;
        p.values[name][k] = effect_from_unit(ep, u_null + f * (u_far - u_null));
        p.pred = predict(p.theta, p.values);
        profile_observation(p, effects, rows);
        const Eigen::VectorXd r = residual(p.pred, p.values, rows);
        const Eigen::VectorXd du = bounded_gauss_newton_step(A_base, r, u_base, base_trust);
        const double predicted = (r + A_base * du).squaredNorm();
        if (predicted >= best_predicted) continue;
        best_predicted = predicted;
        best = p;
        for (int j = 0; j < searched_; ++j) {
          const auto& bp = spec_.job.parameters[static_cast<size_t>(j)];
          best.theta[static_cast<size_t>(j)] = from_unit(bp, std::clamp(u_base(j) + du(j), 0.0, 1.0));
        }
      }
      if (best.theta.empty()) continue;
      best.pred = predict(best.theta, best.values);
      profile_observation(best, effects, rows);
      if (best.chi2 < q.chi2 - 1e-6) q = std::move(best);
    }
  }
}

FitOutcome Diagnosis::local_refit(const std::vector<std::string>& effects, const std::vector<size_t>& fit_targets) {
  // The start: the current model when each of its effects is in `effects` (a nested refit), else
  // the incumbent; the other effects at their null values.
  bool nested = true;
  for (const auto& [name, p] : cur_values_) nested = nested && std::find(effects.begin(), effects.end(), name) != effects.end();
  Point q = nested ? Point{cur_theta_, {}, cur_pred_, 0.0} : Point{theta_, {}, base_, 0.0};
  for (const auto& name : effects) {
    if (nested && cur_values_.count(name)) {
      q.values[name] = cur_values_.at(name);
      continue;
    }
    std::vector<double> null;
    for (const auto& ep : layer_.effect(name)->parameters) null.push_back(ep.null_value);
    q.values[name] = null;
  }
  scan_new_amplitudes(q, effects, fit_targets);
  FitJacobian jac;
  polish(q, effects, fit_targets, &jac);
  const Eigen::VectorXd unit_var = gauss_newton_unit_variances(jac.A);
  FitOutcome out;
  out.theta = q.theta;
  out.effects = q.values;
  out.prediction = q.pred;
  std::map<std::pair<std::string, size_t>, double> effect_var;
  for (size_t c = 0; c < jac.coordinates.size(); ++c) {
    const auto& x = jac.coordinates[c];
    if (x.base >= 0) {
      const auto& p = spec_.job.parameters[static_cast<size_t>(x.base)];
      const double u = to_unit(p, out.theta[static_cast<size_t>(x.base)]);
      const double se = physical_stderr(unit_var(static_cast<Eigen::Index>(c)), u, [&](double v) { return from_unit(p, v); });
      out.base_fits.push_back({p.name, p.unit, out.theta[static_cast<size_t>(x.base)], se, at_unit_bound(u)});
    } else {
      effect_var[{x.effect, x.k}] = unit_var(static_cast<Eigen::Index>(c));
    }
  }
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    for (size_t k = 0; k < e->parameters.size(); ++k) {
      const auto& ep = e->parameters[k];
      const double v = out.effects[name][k], u = effect_to_unit(ep, v);
      const double se = physical_stderr(effect_var.at({name, k}), u, [&](double w) { return effect_from_unit(ep, w); });
      out.effect_fits.push_back({name + "." + ep.name, ep.unit, v, se, !ep.shape && at_unit_bound(u)});
    }
  }
  out.z = whiten(observe_all(out.prediction.results, out.effects));
  out.chi2 = out.z.squaredNorm();
  return out;
}

FitOutcome Diagnosis::refit(const std::vector<std::string>& effects, const std::vector<size_t>& fit_targets, const std::string& stage) {
  if (local_refits()) {
    progress(stage, "refit with " + (effects.empty() ? std::string("no effect") : effects.back()) + " (local)");
    return local_refit(effects, fit_targets);
  }
  EffectValues null_values;
  JobSpec job = refit_job(spec_, layer_, effects, fit_targets, sig_, null_values);
  job.probe_undetermined = false;  // a refit is scored by its misfit (as the base calibration, diagnosis.cpp)
  for (const auto& id : target_experiments(spec_.job)) job.experiments[id][kBlock] = diag_block(id, null_values);
  progress(stage, "refit with " + (effects.empty() ? std::string("no effect") : effects.back()));
  CalibrationResult r = calibrate(job, layer_, calibration_options());
  FitOutcome out;
  read_refit(r, spec_.job.parameters.size(), layer_, effects, out);
  out.prediction = predict(out.theta, out.effects);
  // The surrogate's optimum is one start; the current model with the new effect at its null is the
  // other (a nested model fitted from there cannot end worse than the current one). The better of
  // the two is polished on the real predictions.
  Point a{out.theta, out.effects, out.prediction, 0.0};
  profile_observation(a, effects, fit_targets);
  Point b{cur_theta_, null_values, cur_pred_, 0.0};
  for (const auto& [name, p] : cur_values_) if (b.values.count(name)) b.values[name] = p;
  profile_observation(b, effects, fit_targets);
  Point& best = a.chi2 <= b.chi2 ? a : b;
  polish(best, effects, fit_targets);
  out.theta = best.theta;
  out.effects = best.values;
  out.prediction = best.pred;
  // Values and bounds of the polished point (the stderrs stay the surrogate fit's).
  for (size_t j = 0; j < out.base_fits.size(); ++j) {
    const auto& p = spec_.job.parameters[j];
    const double u = to_unit(p, out.theta[j]);
    out.base_fits[j].value = out.theta[j];
    out.base_fits[j].at_bound = at_unit_bound(u);
  }
  size_t f = 0;
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    for (size_t q = 0; q < e->parameters.size(); ++q, ++f) {
      const auto& ep = e->parameters[q];
      const double v = out.effects[name][q], u = effect_to_unit(ep, v);
      out.effect_fits[f].value = v;
      out.effect_fits[f].at_bound = !ep.shape && at_unit_bound(u);
    }
  }
  out.z = whiten(observe_all(out.prediction.results, out.effects));
  out.chi2 = out.z.squaredNorm();
  return out;
}

}  // namespace regocal::detail
