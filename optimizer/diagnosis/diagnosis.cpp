// diagnose(): the run of one diagnosis, stage by stage (optimizer/diagnosis/diagnosis_run.hpp).
// Stages 1-5 are here: the incumbent, its seeds and gap map, the Jacobians with the incumbent's
// standard errors and the cross-experiment consistency, the effect signatures with the projected
// score test, and the verdicts.
#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "optimizer/diagnosis/diagnosis_run.hpp"

namespace regocal {

namespace detail {

Diagnosis::Diagnosis(const DiagnosisSpec& spec, Evaluator& evaluator, const DiagnosisOptions& options)
    : spec_(spec), options_(options), layer_(evaluator, spec, obs_targets(spec)) {
  n_ = spec.job.targets.size();
  m_ = n_ + spec.probes.size();
  measured_.resize(static_cast<Eigen::Index>(n_));
  sigma_meas_.resize(static_cast<Eigen::Index>(n_));
  for (size_t i = 0; i < n_; ++i) {
    measured_(static_cast<Eigen::Index>(i)) = spec.job.targets[i].value;
    sigma_meas_(static_cast<Eigen::Index>(i)) = spec.job.targets[i].sigma;
  }
  for (int k = 0; k < spec.seeds; ++k) seeds_.push_back(spec.first_seed + k);
  searched_ = static_cast<int>(spec.job.parameters.size());
}

DiagnosisReport Diagnosis::run() {
  DiagnosisReport rep;
  rep.name = spec_.name;
  rep.simulant = spec_.simulant;
  rep.not_applicable = spec_.not_applicable;
  sigma_sur_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n_));
  seed_sd_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m_));
  sig_ = sigma_meas_;

  rep.refits = spec_.refits;
  rep.jacobians = local_refits() ? "common-seed differences at the incumbent (stages 3-4), reused by every refit and polish"
                                 : "common-seed differences: at the incumbent for the score tests, at each fit's start for its polish";
  find_incumbent(rep);      // 1.
  seed_incumbent();         // 2.
  if (local_refits()) {
    // The base Jacobian first: the base polish steps on it, as every later fit does.
    base_jacobian();        // 3.
    polish_base(rep);
    whiten_base_jacobian();
  } else {
    polish_base(rep);
    base_jacobian();        // 3.
  }
  finish_incumbent(rep);
  incumbent_stderrs(rep);
  consistency_checks(rep);
  effect_signatures();      // 4.
  for (size_t e = 0; e < spec_.effects.size(); ++e) rep.effects.push_back(verdict_of(e));  // 5.
  distinguishability(rep);
  select_effects(rep);      // 6.
  // 7. Shrinkage on the held-out targets: base against the selected model, RMSE in physical units.
  for (const auto& h : spec_.holdouts) rep.holdouts.push_back(holdout(h, rep.selected));
  // 8. Transfers: this data set's targets predicted with the source's base and final models.
  for (const auto& t : spec_.transfers) rep.holdouts.push_back(transfer(t, theta_));
  // Ranking for the report: accepted first (by step), then by score p-value.
  std::stable_sort(rep.effects.begin(), rep.effects.end(), [](const EffectVerdict& a, const EffectVerdict& b) {
    if (a.accepted != b.accepted) return a.accepted;
    if (a.accepted) return a.step < b.step;
    return a.p_value < b.p_value;
  });
  rep.evaluations = layer_.evaluations;
  rep.cached = layer_.cached;
  count_stage_runs();
  rep.runs_by_stage = runs_by_stage_;
  rep.chord_refusals = chord_refusals_;
  rep.chord_held_from = chord_held_from_;
  return rep;
}

ModelPrediction Diagnosis::prediction_at(const std::vector<double>& theta, const EffectValues& values) {
  const Prediction p = predict(theta, values);
  ModelPrediction out;
  out.mean.assign(p.mean.data(), p.mean.data() + p.mean.size());
  out.sd.assign(p.sd.data(), p.sd.data() + p.sd.size());
  out.simulated = layer_.evaluations - layer_.cached;
  out.results = p.results;
  return out;
}

ModelPrediction Diagnosis::observed(const ModelPrediction& runs, const EffectValues& values) const {
  Eigen::VectorXd sd;
  const Eigen::VectorXd mean = observe_all(runs.results, values, &sd);
  ModelPrediction out;
  out.mean.assign(mean.data(), mean.data() + mean.size());
  out.sd.assign(sd.data(), sd.data() + sd.size());
  out.results = runs.results;
  return out;
}

// 1. Incumbent: given, or the base model calibrated through the existing calibration.
void Diagnosis::find_incumbent(DiagnosisReport& rep) {
  theta_.clear();
  if (!spec_.incumbent.empty()) {
    for (const auto& p : spec_.job.parameters) theta_.push_back(spec_.incumbent.at(p.name));
    return;
  }
  progress("base", "calibrating the base model");
  JobSpec job = spec_.job;
  // The diagnosis compares models by their misfit; whether the targets determine a parameter is
  // its report's business (the incumbent's standard errors), not a reason to spend the budget.
  job.probe_undetermined = false;
  for (size_t i = 0; i < n_; ++i) job.targets[i].field = "_obs." + obs_key(i);
  for (const auto& id : target_experiments(job)) job.experiments[id][kBlock] = diag_block(id, {});
  CalibrationResult r = calibrate(job, layer_, calibration_options());
  for (const auto& p : r.parameters) theta_.push_back(p.value);
  // The incumbent was placed by the surrogate: its predictive sd at the optimum is part of the gap's uncertainty.
  for (size_t i = 0; i < n_; ++i) sigma_sur_(static_cast<Eigen::Index>(i)) = r.residuals[i].surrogate_sd;
  rep.incumbent_calibrated = true;
}

// 2. Seeds at the incumbent: mean, seed-to-seed scatter, sigma_total; then (polish_base) the base
// model polished and (finish_incumbent) its gap map.
void Diagnosis::seed_incumbent() {
  progress("seeds", std::to_string(seeds_.size()) + " seeds at the incumbent", 1);
  base_ = predict(theta_, {});
  set_seed_scatter(base_);
}

void Diagnosis::set_seed_scatter(const Prediction& p) {
  seed_sd_ = p.sd;
  sig_all_ = sigma_total(m_);
  sig_ = sig_all_.head(static_cast<Eigen::Index>(n_));
}

void Diagnosis::polish_base(const DiagnosisReport& rep) {
  if ((!rep.incumbent_calibrated && !spec_.polish_incumbent) || spec_.polish_steps <= 0) return;
  // The base model is polished like every refit, so that delta BIC compares two optima (a base
  // fit left short of its optimum credits any effect with the base parameters' own gain).
  Point q{theta_, {}, base_, 0.0};
  polish(q, {}, all_targets());
  if (q.theta != theta_) {
    theta_ = q.theta;
    base_ = q.pred;
    set_seed_scatter(base_);
  }
}

void Diagnosis::finish_incumbent(DiagnosisReport& rep) {
  for (size_t k = 0; k < theta_.size(); ++k) {
    const auto& p = spec_.job.parameters[k];
    rep.incumbent.push_back({p.name, p.unit, theta_[k], 0.0, at_unit_bound(to_unit(p, theta_[k]))});
  }
  rep.gap_map = gap_map(base_, searched_);
  z_ = whiten(base_.mean);
}

// 3. Jacobian of the base parameters in unit coordinates, whitened (rows: job targets then probes).
void Diagnosis::base_jacobian() {
  progress("jacobian", "base parameters", searched_);
  jt_raw_.resize(static_cast<Eigen::Index>(m_), searched_);
  for (int j = 0; j < searched_; ++j) {
    const auto& p = spec_.job.parameters[static_cast<size_t>(j)];
    double u = to_unit(p, theta_[static_cast<size_t>(j)]);
    const double step = local_refits() ? kLocalJacobianStep : 0.05;
    double h = u + step <= 1.0 ? step : -step;
    std::vector<double> th = theta_;
    th[static_cast<size_t>(j)] = from_unit(p, u + h);
    Prediction q = predict(th, {});
    jt_raw_.col(j) = ((q.mean - base_.mean).array() / h).matrix();
  }
  whiten_base_jacobian();
}

// sigma_total follows the seed scatter of the current incumbent (the local method's base polish
// moves it after the Jacobian was taken).
void Diagnosis::whiten_base_jacobian() {
  jt_ = (jt_raw_.array().colwise() / sig_all_.array()).matrix();
}

// Standard errors of the incumbent: the Gauss-Newton covariance (J'J)^-1 of the whitened target
// residuals in unit coordinates (sigma_total known, so no residual scaling), mapped to physical
// units by the local slope of from_unit. A parameter with a share of a direction the targets do
// not constrain (eigenvalue of J'J below 1e-10 of the largest) gets an infinite error: reported
// as null, "not determined" in report.md.
void Diagnosis::incumbent_stderrs(DiagnosisReport& rep) const {
  const Eigen::VectorXd unit_var = gauss_newton_unit_variances(jt_.topRows(static_cast<Eigen::Index>(n_)));
  for (int j = 0; j < searched_; ++j) {
    const double var = unit_var(j);
    const auto& p = spec_.job.parameters[static_cast<size_t>(j)];
    rep.incumbent[static_cast<size_t>(j)].stderr_ =
        physical_stderr(var, to_unit(p, theta_[static_cast<size_t>(j)]), [&](double u) { return from_unit(p, u); });
  }
}

// Cross-experiment consistency: a parameter shared by several experiments fitted separately on
// each experiment's targets (one Gauss-Newton step from the incumbent, other parameters fixed).
void Diagnosis::consistency_checks(DiagnosisReport& rep) const {
  for (int j = 0; j < searched_; ++j) {
    const auto& p = spec_.job.parameters[static_cast<size_t>(j)];
    std::set<std::string> on;
    for (const auto& k : p.keys) on.insert(k.experiment);
    if (on.size() < 2) continue;
    ConsistencyCheck c;
    c.parameter = p.name, c.unit = p.unit;
    std::vector<double> du, se;
    for (const auto& id : on) {
      double jj = 0, jz = 0;
      for (size_t i = 0; i < n_; ++i) {
        if (spec_.job.targets[i].experiment != id) continue;
        double a = jt_(static_cast<Eigen::Index>(i), j);
        jj += a * a, jz += a * z_(static_cast<Eigen::Index>(i));
      }
      if (!(jj > 1e-12)) continue;
      du.push_back(jz / jj);
      se.push_back(1.0 / std::sqrt(jj));
      double u0 = to_unit(p, theta_[static_cast<size_t>(j)]);
      double v = from_unit(p, std::clamp(u0 + du.back(), -0.5, 1.5));
      c.experiments.push_back(id);
      c.values.push_back(v);
      // Standard error in physical units through the local slope of from_unit.
      c.stderrs.push_back(se.back() * std::abs(from_unit(p, u0 + 1e-4) - from_unit(p, u0)) / 1e-4);
    }
    if (du.size() < 2) continue;
    double wsum = 0, mean = 0;
    for (size_t k = 0; k < du.size(); ++k) wsum += 1 / (se[k] * se[k]), mean += du[k] / (se[k] * se[k]);
    mean /= wsum;
    for (size_t k = 0; k < du.size(); ++k) c.chi2 += (du[k] - mean) * (du[k] - mean) / (se[k] * se[k]);
    c.p_value = chi2_survival(c.chi2, static_cast<double>(du.size() - 1));
    c.consistent = c.p_value >= kGroupAlpha;
    rep.gap_map.consistency.push_back(c);
  }
}

// 4. An effect's signature (finite differences of its amplitudes from the null, at the incumbent)
// and the projected score test; shape parameters on a grid of their range (the score is
// maximised over it; p-value Sidak-adjusted).
Signature Diagnosis::signature_of(const Effect& eff) {
  const auto M = static_cast<Eigen::Index>(m_);
  const Eigen::MatrixXd Jt_n = jt_.topRows(static_cast<Eigen::Index>(n_));
  std::vector<size_t> amp, shape;
  for (size_t k = 0; k < eff.parameters.size(); ++k) (eff.parameters[k].shape ? shape : amp).push_back(k);
  std::vector<double> grid = shape.empty() ? std::vector<double>{0.0} : std::vector<double>{0.15, 0.5, 0.85};
  // An engine effect runs one prediction per amplitude and grid value; an observation effect none.
  progress("jacobian", eff.name, eff.level == "engine" ? static_cast<int>(grid.size() * amp.size()) : 0);
  Signature best;
  best.test.p_value = 2.0;
  for (double g : grid) {
    std::vector<double> null;
    for (const auto& ep : eff.parameters) null.push_back(ep.shape ? effect_from_unit(ep, g) : ep.null_value);
    Eigen::MatrixXd Je(M, static_cast<Eigen::Index>(amp.size()));
    std::vector<double> unit_steps, steps;
    for (size_t a = 0; a < amp.size(); ++a) {
      const auto& ep = eff.parameters[amp[a]];
      double u = effect_to_unit(ep, ep.null_value);
      double h = u + 0.1 <= 1.0 ? 0.1 : -0.1;
      std::vector<double> v = null;
      v[amp[a]] = effect_from_unit(ep, u + h);
      unit_steps.push_back(h);
      steps.push_back(v[amp[a]] - ep.null_value);
      EffectValues ev = {{eff.name, v}};
      Eigen::VectorXd y = eff.level == "engine" ? predict(theta_, ev).mean : observe_all(base_.results, ev);
      Je.col(static_cast<Eigen::Index>(a)) = ((y - base_.mean).array() / h / sig_all_.array()).matrix();
    }
    ScoreTest t = projected_score_test(z_, Jt_n, Je.topRows(static_cast<Eigen::Index>(n_)));
    if (t.dof > 0) t.p_value = 1.0 - std::pow(1.0 - t.p_value, static_cast<double>(grid.size()));
    if (t.p_value < best.test.p_value || (best.test.p_value > 1.0)) best = {Je, t, {g}, amp, unit_steps, steps};
  }
  return best;
}

void Diagnosis::effect_signatures() {
  sigs_.assign(spec_.effects.size(), Signature{});
  for (size_t e = 0; e < spec_.effects.size(); ++e) sigs_[e] = signature_of(spec_.effects[e]);
}

namespace {

// What one amplitude parameter of an effect moves: the signature column times its step, per
// target and probe, in sigma_total and in the target's unit.
EffectSensitivity sensitivity_of(const DiagnosisSpec& spec, const EffectParameter& ep, const Signature& sig, size_t a,
                                 const Eigen::VectorXd& sig_all) {
  const size_t n = spec.job.targets.size();
  EffectSensitivity s;
  s.parameter = ep.name, s.unit = ep.unit, s.step = sig.steps[a];
  for (Eigen::Index i = 0; i < sig.J.rows(); ++i) {
    const auto k = static_cast<size_t>(i);
    const TargetSpec& ts = k < n ? spec.job.targets[k] : spec.probes[k - n].target;
    const double dz = sig.J(i, static_cast<Eigen::Index>(a)) * sig.unit_steps[a];
    s.targets.push_back(ts.name), s.units.push_back(ts.unit);
    s.shift_sigma.push_back(dz), s.shift.push_back(dz * sig_all(i));
  }
  return s;
}

}  // namespace

// 5. The verdict of effect e: significance (Bonferroni over effects), confounding, sensitivity,
// and for a confounded effect the probe that would separate it.
EffectVerdict Diagnosis::verdict_of(size_t e) const {
  const double n_eff = static_cast<double>(std::max<size_t>(1, spec_.effects.size()));
  const Effect& eff = spec_.effects[e];
  EffectVerdict v;
  v.name = eff.name, v.level = eff.level, v.needs_dem_runs = eff.needs_dem_runs;
  const auto& t = sigs_[e].test;
  v.score = t.statistic, v.dof = t.dof, v.p_value = std::min(1.0, t.p_value);
  v.p_adjusted = std::min(1.0, v.p_value * n_eff);
  v.absorbed_fraction = t.absorbed_fraction;
  v.significant = t.dof > 0 && v.p_adjusted < spec_.alpha;
  v.confounded = t.absorbed_fraction > kConfounded;
  v.separating_experiment = eff.separating_experiment;
  for (size_t a = 0; a < sigs_[e].amplitudes.size(); ++a) {
    v.sensitivity.push_back(sensitivity_of(spec_, eff.parameters[sigs_[e].amplitudes[a]], sigs_[e], a, sig_all_));
  }
  if (!v.confounded || spec_.probes.empty()) return v;
  // The probe that, added to the data, leaves the largest part of the signature unabsorbed.
  double best_kappa = t.absorbed_fraction;
  for (size_t q = 0; q < spec_.probes.size(); ++q) {
    std::vector<Eigen::Index> rows;
    for (size_t i = 0; i < n_; ++i) rows.push_back(static_cast<Eigen::Index>(i));
    rows.push_back(static_cast<Eigen::Index>(n_ + q));
    Eigen::MatrixXd A = jt_(rows, Eigen::all), B = sigs_[e].J(rows, Eigen::all);
    ScoreTest tq = projected_score_test(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(rows.size())), A, B);
    if (tq.absorbed_fraction < best_kappa - 0.05) {
      best_kappa = tq.absorbed_fraction;
      const auto& pr = spec_.probes[q].target;
      v.separating_experiment = pr.experiment + " " + pr.field + " (" + pr.name + ", sigma " + std::to_string(pr.sigma) + " " +
                                pr.unit + "): absorbed fraction would drop to " + std::to_string(best_kappa);
    }
  }
  return v;
}

// Pairwise distinguishability of the projected signatures.
void Diagnosis::distinguishability(DiagnosisReport& rep) const {
  const Eigen::MatrixXd Jt_n = jt_.topRows(static_cast<Eigen::Index>(n_));
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(static_cast<Eigen::Index>(n_), static_cast<Eigen::Index>(n_)) - column_projector(Jt_n);
  for (size_t a = 0; a < spec_.effects.size(); ++a) {
    rep.distinguishability_names.push_back(spec_.effects[a].name);
    std::vector<double> row;
    for (size_t b = 0; b < spec_.effects.size(); ++b) {
      row.push_back(canonical_correlation(P * sigs_[a].J.topRows(static_cast<Eigen::Index>(n_)),
                                          P * sigs_[b].J.topRows(static_cast<Eigen::Index>(n_))));
    }
    rep.distinguishability.push_back(row);
  }
}

}  // namespace detail

DiagnosisReport diagnose(const DiagnosisSpec& spec, Evaluator& evaluator, const DiagnosisOptions& options) {
  detail::Diagnosis d(spec, evaluator, options);
  return d.run();
}

ModelPrediction predict_model(const DiagnosisSpec& spec, Evaluator& evaluator, const std::vector<double>& theta,
                              const std::map<std::string, std::vector<double>>& effects, const DiagnosisOptions& options) {
  if (theta.size() != spec.job.parameters.size()) {
    throw ConfigError("theta", "needs " + std::to_string(spec.job.parameters.size()) + " values (the job's parameters), not " +
                                   std::to_string(theta.size()));
  }
  for (const auto& [name, p] : effects) {
    const Effect* e = find_effect(spec.effects, name);
    if (!e) throw ConfigError("effects." + name, "is not an effect of the spec");
    if (p.size() != e->parameters.size()) {
      throw ConfigError("effects." + name, "needs " + std::to_string(e->parameters.size()) + " parameter values");
    }
  }
  detail::Diagnosis d(spec, evaluator, options);
  return d.prediction_at(theta, effects);
}

namespace {
// observe_model's evaluator: it reads stored results only, so any DEM run would be a defect.
class NoRunEvaluator final : public Evaluator {
 public:
  Evaluation evaluate(const json&, const RunContext&) override {
    throw std::logic_error("observe_model runs no DEM: it reads the stored results it is given");
  }
};
}  // namespace

ModelPrediction observe_model(const DiagnosisSpec& spec, const ModelPrediction& runs,
                              const std::map<std::string, std::vector<double>>& effects) {
  for (const auto& [name, p] : effects) {
    const Effect* e = find_effect(spec.effects, name);
    if (!e) throw ConfigError("effects." + name, "is not an effect of the spec");
    if (e->level != "observation") throw ConfigError("effects." + name, "is an engine effect: it needs DEM runs (predict_model)");
    if (p.size() != e->parameters.size()) {
      throw ConfigError("effects." + name, "needs " + std::to_string(e->parameters.size()) + " parameter values");
    }
  }
  std::vector<std::string> experiments;
  for (const auto& t : spec.job.targets) experiments.push_back(t.experiment);
  for (const auto& p : spec.probes) experiments.push_back(p.target.experiment);
  for (const auto& x : experiments) {
    if (!runs.results.count(x)) throw ConfigError("runs", "has no stored results of experiment '" + x + "'");
  }
  NoRunEvaluator none;
  const detail::Diagnosis d(spec, none, {});
  return d.observed(runs, effects);
}

}  // namespace regocal
