// The numerics every stage of a diagnosis uses: DEM predictions over the seeds through the effect
// layer, whitening by sigma_total, the exact profile of observation-effect parameters, the local
// Gauss-Newton polish on the real predictions, and a refit through calibrate().
#include <algorithm>
#include <cmath>

#include "optimizer/diagnosis/diagnosis_run.hpp"
#include "optimizer/nlopt_search.hpp"

namespace regocal::detail {

std::vector<ObsTarget> Diagnosis::obs_targets(const DiagnosisSpec& spec) {
  std::vector<ObsTarget> t;
  for (size_t i = 0; i < spec.job.targets.size(); ++i) t.push_back({spec.job.targets[i].experiment, spec.job.targets[i].field, spec.targets[i]});
  for (const auto& p : spec.probes) t.push_back({p.target.experiment, p.target.field, p.info});
  return t;
}

void Diagnosis::progress(const std::string& stage, const std::string& message, int predictions) {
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
  p.mean = observe_all(p, values, &p.sd);
  return p;
}

Eigen::VectorXd Diagnosis::observe_all(const Prediction& p, const EffectValues& values, Eigen::VectorXd* sd) const {
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m_));
  if (sd) *sd = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m_));
  for (size_t i = 0; i < m_; ++i) {
    const std::string& exp = i < n_ ? spec_.job.targets[i].experiment : spec_.probes[i - n_].target.experiment;
    const auto& rs = p.results.at(exp);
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
  Eigen::VectorXd z = whiten(observe_all(p, values));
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
  if (!ub.empty()) q.values = values_at(ub), q.chi2 = best;
}

namespace {

// The unit coordinates of a polish: DEM-level ones first (base parameters, engine effects: moving
// them costs a prediction), then the observation parameters (profiled on stored results).
class PolishCoordinates {
 public:
  struct Coord {
    int base;  // index of a base parameter, or -1 for an engine-effect parameter
    std::string effect;
    size_t k;
  };
  PolishCoordinates(const JobSpec& job, const EffectLayer& layer, std::vector<Coord> coords, std::vector<ObsSlot> slots)
      : job_(job), layer_(layer), coords_(std::move(coords)), slots_(std::move(slots)) {}

  size_t dem_level() const { return coords_.size(); }
  size_t size() const { return coords_.size() + slots_.size(); }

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
// u0 + dx in the unit box (the small damping picks the shortest step along directions A does not see).
Eigen::VectorXd bounded_gauss_newton_step(const Eigen::MatrixXd& A, const Eigen::VectorXd& r0, const Eigen::VectorXd& u0) {
  const size_t d = static_cast<size_t>(u0.size());
  std::vector<double> x(d, 0.0), lo(d), hi(d);
  for (size_t c = 0; c < d; ++c) lo[c] = -u0(static_cast<Eigen::Index>(c)), hi[c] = 1.0 - u0(static_cast<Eigen::Index>(c));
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

// Local polish on the real predictions: Gauss-Newton (chord) steps from a finite-difference
// Jacobian at the start, over the DEM-level coordinates (base parameters, engine effects) jointly
// with the observation parameters, each step bounded to the unit box and accepted only when the
// predicted chi-square falls (else halved twice); observation parameters re-profiled at every point.
void Diagnosis::polish(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows) {
  profile_observation(q, effects, rows);
  if (spec_.polish_steps <= 0) return;
  std::vector<PolishCoordinates::Coord> coords;
  for (int j = 0; j < searched_; ++j) coords.push_back({j, "", 0});
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    if (e->level == "engine") for (size_t k = 0; k < e->parameters.size(); ++k) coords.push_back({-1, name, k});
  }
  const PolishCoordinates u_of(spec_.job, layer_, std::move(coords), obs_slots(effects));
  const size_t nd = u_of.dem_level(), d = u_of.size();
  // Planned: one prediction per DEM-level coordinate, then at most three per Gauss-Newton step.
  progress("polish", effects.empty() ? std::string("base model") : effects.back(), static_cast<int>(nd) + 3 * spec_.polish_steps);
  Eigen::VectorXd r0 = residual(q.pred, q.values, rows);
  const auto R = static_cast<Eigen::Index>(rows.size());
  Eigen::MatrixXd A(R, static_cast<Eigen::Index>(d));  // d residual / d unit coordinate
  for (size_t c = 0; c < d; ++c) {
    const double u = u_of.get(q, c);
    const double h = c < nd ? (u + 0.05 <= 1.0 ? 0.05 : -0.05) : (u + 0.02 <= 1.0 ? 0.02 : -0.02);
    Point p = q;
    u_of.set(p, c, u + h);
    if (c < nd) p.pred = predict(p.theta, p.values);
    A.col(static_cast<Eigen::Index>(c)) = (residual(c < nd ? p.pred : q.pred, p.values, rows) - r0) / h;
  }
  for (int step = 0; step < spec_.polish_steps; ++step) {
    Eigen::VectorXd u0(static_cast<Eigen::Index>(d));
    for (size_t c = 0; c < d; ++c) u0(static_cast<Eigen::Index>(c)) = u_of.get(q, c);
    const Eigen::VectorXd dx = bounded_gauss_newton_step(A, r0, u0);
    if (dx.norm() < 1e-6) break;
    bool moved = false;
    for (double t : {1.0, 0.5, 0.25}) {
      Point p = q;
      for (size_t c = 0; c < d; ++c) u_of.set(p, c, u0(static_cast<Eigen::Index>(c)) + t * dx(static_cast<Eigen::Index>(c)));
      p.pred = predict(p.theta, p.values);
      profile_observation(p, effects, rows);
      if (p.chi2 < q.chi2 - 1e-6) {
        q = std::move(p);
        moved = true;
        break;
      }
    }
    if (!moved) break;
    r0 = residual(q.pred, q.values, rows);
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

FitOutcome Diagnosis::refit(const std::vector<std::string>& effects, const std::vector<size_t>& fit_targets, const std::string& stage) {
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
    out.base_fits[j].at_bound = u <= 1e-6 || u >= 1.0 - 1e-6;
  }
  size_t f = 0;
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    for (size_t q = 0; q < e->parameters.size(); ++q, ++f) {
      const auto& ep = e->parameters[q];
      const double v = out.effects[name][q], u = effect_to_unit(ep, v);
      out.effect_fits[f].value = v;
      out.effect_fits[f].at_bound = !ep.shape && (u <= 1e-6 || u >= 1.0 - 1e-6);
    }
  }
  out.z = whiten(observe_all(out.prediction, out.effects));
  out.chi2 = out.z.squaredNorm();
  return out;
}

}  // namespace regocal::detail
