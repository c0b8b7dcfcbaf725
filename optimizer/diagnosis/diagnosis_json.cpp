// to_json of a DiagnosisReport: diagnosis.json of `regocal diagnose` and the HTTP diagnosis result.
#include <cmath>

#include "optimizer/diagnosis/diagnosis.hpp"

namespace regocal {

namespace {

json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json fitted_json(const std::vector<FittedValue>& fs) {
  json a = json::array();
  for (const auto& f : fs) a.push_back({{"name", f.name}, {"unit", f.unit}, {"value", num(f.value)}, {"stderr", num(f.stderr_)}, {"at_bound", f.at_bound}});
  return a;
}

json sensitivity_json(const std::vector<EffectSensitivity>& ss) {
  json a = json::array();
  for (const auto& s : ss) {
    json shifts = json::array();
    for (size_t i = 0; i < s.targets.size(); ++i)
      shifts.push_back({{"target", s.targets[i]}, {"unit", s.units[i]}, {"shift", num(s.shift[i])}, {"shift_sigma", num(s.shift_sigma[i])}});
    a.push_back({{"parameter", s.parameter}, {"unit", s.unit}, {"step", num(s.step)}, {"shifts", shifts}});
  }
  return a;
}

json gap_json(const GapMap& g) {
  json entries = json::array(), groups = json::array(), trends = json::array(), cons = json::array();
  for (const auto& e : g.entries) {
    entries.push_back({{"name", e.name}, {"experiment", e.experiment}, {"field", e.field}, {"unit", e.unit}, {"group", e.group},
                       {"measured", e.measured}, {"simulated", num(e.simulated)}, {"sigma_measurement", e.sigma_measurement},
                       {"seed_sd", num(e.seed_sd)}, {"sigma_seed", num(e.sigma_seed)}, {"sigma_surrogate", num(e.sigma_surrogate)},
                       {"sigma_total", num(e.sigma_total)}, {"z", num(e.z)}, {"attribution_weak", e.attribution_weak}});
  }
  for (const auto& f : g.groups) {
    groups.push_back({{"name", f.name}, {"targets", f.targets}, {"chi2", num(f.chi2)}, {"p_value", num(f.p_value)},
                      {"max_abs_z", num(f.max_abs_z)}, {"flagged", f.flagged}, {"attribution_weak", f.attribution_weak}});
  }
  for (const auto& t : g.trends) {
    trends.push_back({{"covariate", t.covariate}, {"group", t.group}, {"points", t.points}, {"slope_per_unit", num(t.slope)},
                      {"stderr", num(t.stderr_)}, {"t", num(t.t)}, {"flagged", t.flagged}});
  }
  for (const auto& c : g.consistency) {
    cons.push_back({{"parameter", c.parameter}, {"unit", c.unit}, {"experiments", c.experiments}, {"values", c.values},
                    {"stderrs", c.stderrs}, {"chi2", num(c.chi2)}, {"p_value", num(c.p_value)}, {"consistent", c.consistent}});
  }
  return {{"targets", entries}, {"groups", groups}, {"group_flag_p_threshold", g.group_threshold_p},
          {"chi2", num(g.chi2)}, {"dof", g.dof}, {"p_value", num(g.p_value)}, {"misfit", g.misfit},
          {"trends", trends}, {"consistency", cons}};
}

}  // namespace

json to_json(const DiagnosisReport& r) {
  json effects = json::array();
  for (const auto& v : r.effects) {
    effects.push_back({{"name", v.name}, {"level", v.level}, {"needs_dem_runs", v.needs_dem_runs}, {"score", num(v.score)},
                       {"dof", v.dof}, {"p_value", num(v.p_value)}, {"p_adjusted", num(v.p_adjusted)},
                       {"absorbed_fraction", num(v.absorbed_fraction)}, {"confounded", v.confounded},
                       {"separating_experiment", v.separating_experiment}, {"significant", v.significant},
                       {"refitted", v.refitted}, {"accepted", v.accepted}, {"step", v.step}, {"delta_bic", num(v.delta_bic)},
                       {"heldout_shrinkage", num(v.heldout_shrinkage)}, {"heldout_tested", v.heldout_tested},
                       {"criteria", {{"delta_bic_ge_6", v.bic_ok}, {"heldout_gap_shrinks", v.heldout_ok},
                                     {"no_group_worse_by_1_sigma", v.groups_ok}, {"not_at_bound", v.bounds_ok}}},
                       {"reason", v.reason}, {"fitted", fitted_json(v.fitted)}, {"sensitivity", sensitivity_json(v.sensitivity)}});
  }
  json holdouts = json::array();
  for (const auto& h : r.holdouts) {
    holdouts.push_back({{"name", h.name}, {"predict", h.predict}, {"chi2_base", num(h.chi2_base)}, {"chi2_effect", num(h.chi2_effect)},
                        {"shrinkage", num(h.shrinkage)}, {"abs_error_before", h.rmse_before}, {"abs_error_after", h.rmse_after},
                        {"rmse_before", num(h.rmse_before_all)}, {"rmse_after", num(h.rmse_after_all)}, {"unit", h.unit},
                        {"stopped", h.stopped.empty() ? json(nullptr) : json(h.stopped)}, {"kind", h.kind}});
    if (!h.transferred.empty()) holdouts.back()["transferred"] = fitted_json(h.transferred);
  }
  json by_stage = json::array();
  for (const auto& st : r.runs_by_stage) by_stage.push_back({{"stage", st.stage}, {"requested", st.requested}, {"simulated", st.simulated}});
  return {{"name", r.name}, {"simulant", r.simulant}, {"incumbent", fitted_json(r.incumbent)},
          {"incumbent_calibrated", r.incumbent_calibrated}, {"gap_map", gap_json(r.gap_map)},
          {"gap_map_after", gap_json(r.gap_map_after)}, {"effects", effects},
          {"distinguishability", {{"effects", r.distinguishability_names}, {"canonical_correlation", r.distinguishability}}},
          {"selected", r.selected}, {"final_parameters", fitted_json(r.final_parameters)},
          {"unattributed_fraction", num(r.unattributed_fraction)}, {"holdouts", holdouts},
          {"not_applicable", r.not_applicable}, {"evaluations", r.evaluations}, {"cached", r.cached},
          {"runs_by_stage", by_stage}, {"refits", r.refits}, {"jacobians", r.jacobians},
          {"chord_refusals", r.chord_refusals}, {"chord_held_from", r.chord_held_from.empty() ? json(nullptr) : json(r.chord_held_from)}};
}

}  // namespace regocal
