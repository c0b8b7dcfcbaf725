#include "optimizer/diagnosis/twin.hpp"

#include <algorithm>
#include <cmath>

#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/random.hpp"

namespace regocal {

namespace {

struct TwinTarget {
  std::string name;
  std::string experiment;
  std::string field;
  double sigma;
  std::string unit;
  std::string group;
  int replicates;
  double distance_m;         // < 0: no covariate
  std::string lab_operator;  // "" = none
};

// The lab's target structure (configs/jobs/diagnose_lhs1.json) read as the lab recorded it: the
// friction and displacement time series at several sliding distances (not one number each), the
// pin mass at R2..R30, the repose heap read with h/r and by the lab's bottom slope, plus the heap's
// apex angle and the poured packing, which separate rolling resistance, cohesion and the size
// width from sliding friction. Sigmas: standard errors of the lab means where replicates exist,
// reading precision of the figures otherwise (docs/diagnosis.md, "Twin design").
const std::vector<TwinTarget>& twin_targets() {
  static const std::vector<TwinTarget> t = [] {
    std::vector<TwinTarget> v = {
        {"repose h/r", "repose", "angles_deg.h_over_r", 0.63, "deg", "repose", 5, -1, ""},
        {"repose bottom slope", "repose", "angles_deg.h_over_r", 1.3, "deg", "repose", 10, -1, "bottom"},
        {"repose apex", "repose", "angles_deg.top", 1.0, "deg", "repose", 0, -1, ""},
        {"poured packing", "repose", "column_packing_fraction", 0.005, "1", "packing", 0, -1, ""},
        {"mass R2", "pin", "predicted_mass_change_g.R2", 0.003, "g", "pin mass", 0, 12, ""},
        {"mass R6", "pin", "predicted_mass_change_g.R6", 0.003, "g", "pin mass", 0, 36, ""},
        {"mass R15", "pin", "predicted_mass_change_g.R15", 0.003, "g", "pin mass", 0, 90, ""},
        {"mass R30", "pin", "predicted_mass_change_g.R30", 0.003, "g", "pin mass", 0, 180, ""},
        {"displacement R2", "pin", "predicted_pin_displacement_m.R2", 2e-5, "m", "displacement", 0, 12, ""},
        {"displacement R6", "pin", "predicted_pin_displacement_m.R6", 2e-5, "m", "displacement", 0, 36, ""},
        {"displacement R15", "pin", "predicted_pin_displacement_m.R15", 2e-5, "m", "displacement", 0, 90, ""},
        {"displacement R30", "pin", "predicted_pin_displacement_m.R30", 2e-5, "m", "displacement", 0, 180, ""},
    };
    // The friction time series, read at doubling distances (the run-in lasts the first 8-10 m).
    static const char* names[8] = {"cof at 0.5 m", "cof at 1 m", "cof at 2 m", "cof at 4 m", "cof at 8 m", "cof at 16 m", "cof at 32 m", "cof at 64 m"};
    double s = 0.5;
    for (int i = 0; i < 8; ++i, s *= 2) v.push_back({names[i], "pin", "cof_steady", 0.03, "1", "friction", 0, s, ""});
    return v;
  }();
  return t;
}

const double kTruth[3] = {0.45, 0.4, 8e-12};  // mu_s, mu_pin, k_wear m^3/J

// The stylised set is the reduced model's default and is not written into the config (whose text
// seeds the model's scatter: the stylised twins keep their noise realisations).
json twin_configs(const std::string& coefficients) {
  json cfg = {{"repose", {{"experiment", "reduced_repose"}, {"seed", 1},
                          {"pairs", {{"regolith-regolith", {{"sliding_friction", 0.5}, {"rolling_friction", 0.0}, {"surface_energy_J_m2", 1e-7}}}}},
                          {"particles", {{"size_distribution", {{"kind", "uniform"}, {"min_radius_m", 3.75e-5}, {"max_radius_m", 3.75e-5}}}}}}},
              {"pin", {{"experiment", "reduced_pin_on_disc"}, {"seed", 1}, {"pairs", {{"regolith-ptfe", {{"sliding_friction", 0.5}}}}},
                       {"wear", {{"volume_per_shear_work_m3_J", 1e-11}}}}}};
  if (coefficients != "stylised") cfg["repose"]["coefficients"] = coefficients;
  return cfg;
}

// Noise-free truth values of every target with the hidden effect's first parameter at `a`
// (shape parameters at their null), or the missing-effect pattern scaled by `a`.
std::vector<double> truth_values(const std::string& hidden, double a, const std::string& coefficients,
                                 const std::vector<TwinTarget>& targets) {
  json cfg = twin_configs(coefficients);
  cfg["repose"]["pairs"]["regolith-regolith"]["sliding_friction"] = kTruth[0];
  cfg["pin"]["pairs"]["regolith-ptfe"]["sliding_friction"] = kTruth[1];
  cfg["pin"]["wear"]["volume_per_shear_work_m3_J"] = kTruth[2];
  std::vector<Effect> lib = effect_library();
  const Effect* eff = nullptr;
  for (const auto& e : lib) if (e.name == hidden) eff = &e;
  std::vector<double> p;
  if (eff) {
    for (const auto& ep : eff->parameters) p.push_back(ep.null_value);
    p[0] = a;
    if (eff->level == "engine") {
      for (auto& [id, c] : cfg.items()) apply_engine_effect(c, *eff, a);
    }
  }
  std::map<std::string, json> results;
  for (auto& [id, c] : cfg.items()) results[id] = reduced_lab_result(c, false);
  std::vector<double> y;
  for (const auto& t : targets) {
    const json& r = results[t.experiment];
    ObservationContext ctx{&r, t.field, find_result_field(r, t.field)->get<double>(), {}, t.lab_operator};
    if (t.distance_m >= 0) ctx.covariates["sliding_distance_m"] = t.distance_m;
    double v = ctx.value;
    if (eff && eff->level == "observation" && effect_applies(*eff, ctx)) v += eff->term(p, ctx);
    y.push_back(v);
  }
  if (hidden == "missing") {
    // Not in the library: grain interlocking that steepens the apex and loosens the packing while
    // the bottom slope stays (a signature no library effect has), in sigma units times a.
    const std::map<std::string, double> pattern = {{"repose h/r", -0.3}, {"repose apex", 1.0}, {"poured packing", -0.8}};
    for (size_t i = 0; i < y.size(); ++i) {
      auto it = pattern.find(targets[i].name);
      if (it != pattern.end()) y[i] += a * it->second * targets[i].sigma;
    }
  }
  return y;
}

}  // namespace

namespace {

// The twin's targets followed by `extra` ones. The magnitude is measured on the twin's own targets
// only, so an extra target changes what the data see of an effect, not the effect's size.
json make_twin_spec(const std::string& hidden, double magnitude, unsigned long noise_seed, double noise_scale, double* achieved, double* peak,
                    const std::string& coefficients, const std::vector<TwinExtraTarget>& extra) {
  const auto& base_targets = twin_targets();
  std::vector<TwinTarget> tt = base_targets;
  for (const auto& e : extra) tt.push_back({e.name, e.experiment, e.field, e.sigma, e.unit, e.group, e.replicates, -1, e.lab_operator});
  std::vector<double> y0 = truth_values("none", 0.0, coefficients, base_targets);
  std::vector<double> y = truth_values("none", 0.0, coefficients, tt);
  double reached = 0.0, peak_reached = 0.0;
  if (hidden != "none" && magnitude > 0) {
    // Magnitude: the RMS shift, in measurement sigma, over the targets the effect moves at all
    // (its signature measurements). The largest single shift is reported beside it (peak).
    auto shift = [&](double a, double* peak = nullptr) {
      std::vector<double> ya = truth_values(hidden, a, coefficients, base_targets);
      double mx = 0, ss = 0;
      int moved = 0;
      for (size_t i = 0; i < ya.size(); ++i) {
        double d = std::abs(ya[i] - y0[i]) / base_targets[i].sigma;
        mx = std::max(mx, d);
        if (d > 1e-9) ss += d * d, ++moved;
      }
      if (peak) *peak = mx;
      return moved ? std::sqrt(ss / moved) : 0.0;
    };
    double lo = 0, hi = 1.0;
    if (hidden != "missing") {
      for (const auto& e : effect_library()) {
        if (e.name == hidden) lo = e.parameters[0].null_value, hi = e.parameters[0].upper;
      }
      if (lo == hi) throw ConfigError("hidden", "unknown effect '" + hidden + "'");
    } else {
      hi = 100.0;
    }
    double a = hi;
    if (shift(hi) > magnitude) {
      double l = lo, h = hi;
      for (int it = 0; it < 80; ++it) {
        double mid = 0.5 * (l + h);
        (shift(mid) < magnitude ? l : h) = mid;
      }
      a = 0.5 * (l + h);
    }
    y = truth_values(hidden, a, coefficients, tt);
    reached = shift(a, &peak_reached);
  }
  if (achieved) *achieved = reached;
  if (peak) *peak = peak_reached;
  SeededRandom rng(noise_seed);
  json targets = json::array(), info = json::object();
  for (size_t i = 0; i < tt.size(); ++i) {
    const auto& t = tt[i];
    targets.push_back({{"name", t.name}, {"experiment", t.experiment}, {"field", t.field}, {"value", y[i] + noise_scale * t.sigma * rng.normal()},
                       {"sigma", t.sigma}, {"unit", t.unit}});
    json in = {{"group", t.group}, {"replicates", t.replicates}};
    if (t.distance_m >= 0) in["covariates"] = {{"sliding_distance_m", t.distance_m}};
    if (!t.lab_operator.empty()) in["lab_operator"] = t.lab_operator;
    info[t.name] = in;
  }
  json job = {{"name", "twin " + hidden}, {"simulant", "reduced"}, {"experiments", twin_configs(coefficients)},
              {"parameters",
               {{{"name", "mu_s"}, {"unit", "1"}, {"bounds", {0.1, 0.9}},
                 {"keys", {{{"experiment", "repose"}, {"key", "pairs.regolith-regolith.sliding_friction"}}}}},
                {{"name", "mu_pin"}, {"unit", "1"}, {"bounds", {0.1, 0.9}},
                 {"keys", {{{"experiment", "pin"}, {"key", "pairs.regolith-ptfe.sliding_friction"}}}}},
                {{"name", "k_wear"}, {"unit", "m^3/J"}, {"bounds", {1e-12, 1e-10}}, {"log_scale", true},
                 {"keys", {{{"experiment", "pin"}, {"key", "wear.volume_per_shear_work_m3_J"}}}}}}},
              {"targets", targets}, {"budget", 60}, {"seed", 5}, {"batch_size", 2}};
  return {{"name", "twin " + hidden + " at " + std::to_string(magnitude) + " sigma"}, {"simulant", "reduced model"},
          {"job", job}, {"targets", info}, {"seeds", 5}, {"max_refits", 7}, {"max_effects", 3}};
}

}  // namespace

json twin_diagnosis_spec(const std::string& hidden, double magnitude, unsigned long noise_seed, double* achieved, double* peak,
                         const std::string& coefficients) {
  return make_twin_spec(hidden, magnitude, noise_seed, 1.0, achieved, peak, coefficients, {});
}

json twin_noise_free_spec(const std::string& hidden, double magnitude, const std::string& coefficients,
                          const std::vector<TwinExtraTarget>& extra) {
  return make_twin_spec(hidden, magnitude, 1, 0.0, nullptr, nullptr, coefficients, extra);
}

TwinCase run_twin_case(const std::string& hidden, double magnitude, unsigned long noise_seed, int threads,
                       const std::string& coefficients, const std::string& refits) {
  TwinCase c;
  c.truth = hidden;
  c.magnitude = magnitude;
  json j = twin_diagnosis_spec(hidden, magnitude, noise_seed, &c.achieved, &c.peak, coefficients);
  j["refits"] = refits;
  DiagnosisSpec spec = parse_diagnosis_spec(j, ".", JobSpecOptions{false});
  ReducedLabEvaluator ev;
  DiagnosisOptions o;
  o.threads = threads;
  record_verdict(c, diagnose(spec, ev, o));
  return c;
}

void record_verdict(TwinCase& c, const DiagnosisReport& r) {
  c.selected = r.selected;
  c.verdict = r.selected.empty() ? "unattributed" : r.selected.front();
  c.gap_flagged = r.gap_map.misfit;
  c.simulated = r.evaluations - r.cached;
  c.top_score_p = std::numeric_limits<double>::quiet_NaN();
  for (const auto& v : r.effects) if (v.name == c.truth) c.top_score_p = v.p_adjusted;
}

TwinReport run_twin_matrix(const TwinOptions& options) {
  TwinReport rep;
  reduced_repose_coefficients(options.coefficients);  // an unknown set fails before any case runs
  rep.evaluator = "reduced lab model (optimizer/diagnosis/reduced_lab.hpp), " + options.coefficients +
                  " coefficients, not the DEM engine";
  rep.coefficients = options.coefficients;
  rep.refits = options.refits;
  std::vector<std::string> truths;
  for (const auto& e : effect_library()) truths.push_back(e.name);
  std::vector<std::tuple<std::string, double, int>> plan;
  for (const auto& t : truths)
    for (double m : options.magnitudes)
      for (int r = 0; r < options.replicates; ++r) plan.emplace_back(t, m, r);
  for (double m : options.magnitudes)
    for (int r = 0; r < options.replicates; ++r) plan.emplace_back("none", m, r), plan.emplace_back("missing", m, r);
  int done = 0;
  for (const auto& [t, m, r] : plan) {
    unsigned long seed = options.seed + 7919UL * static_cast<unsigned long>(done);
    TwinCase c = run_twin_case(t, t == "none" ? 0.0 : m, seed, options.threads, options.coefficients, options.refits);
    c.magnitude = m;
    c.replicate = r;
    rep.cases.push_back(c);
    ++done;
    if (options.progress) options.progress(c, done, static_cast<int>(plan.size()));
  }
  summarise_twin_cases(rep, truths, truths, options.magnitudes);
  return rep;
}

void summarise_twin_cases(TwinReport& rep, const std::vector<std::string>& truths, const std::vector<std::string>& verdicts,
                          const std::vector<double>& magnitudes) {
  rep.truth_labels = truths;
  rep.truth_labels.push_back("none");
  rep.truth_labels.push_back("missing");
  rep.verdict_labels = verdicts;
  rep.verdict_labels.push_back("unattributed");
  rep.confusion.assign(rep.truth_labels.size(), std::vector<double>(rep.verdict_labels.size(), 0.0));
  auto index = [](const std::vector<std::string>& v, const std::string& s) {
    auto it = std::find(v.begin(), v.end(), s);
    if (it == v.end()) throw ConfigError("verdict", "'" + s + "' is not a label of the twin matrix");
    return static_cast<size_t>(it - v.begin());
  };
  int nulls = 0, null_flags = 0, attributable = 0, wrong = 0;
  for (const auto& c : rep.cases) {
    rep.confusion[index(rep.truth_labels, c.truth)][index(rep.verdict_labels, c.verdict)] += 1;
    if (c.truth == "none") {
      ++nulls;
      null_flags += c.verdict != "unattributed";
    } else {
      ++attributable;
      wrong += c.verdict != "unattributed" && c.verdict != c.truth;
    }
  }
  rep.recall.clear();
  for (double m : magnitudes) {
    int n = 0, ok = 0;
    for (const auto& c : rep.cases) {
      if (c.truth == "none" || c.truth == "missing" || c.magnitude != m) continue;
      ++n;
      ok += c.verdict == c.truth;
    }
    rep.recall.emplace_back(m, n ? static_cast<double>(ok) / n : 0.0);
  }
  rep.false_flag_rate = nulls ? static_cast<double>(null_flags) / nulls : 0.0;
  rep.wrong_attribution_rate = attributable ? static_cast<double>(wrong) / attributable : 0.0;
}

json to_json(const TwinReport& r) {
  json cases = json::array();
  for (const auto& c : r.cases) {
    cases.push_back({{"truth", c.truth}, {"magnitude_sigma", c.magnitude}, {"achieved_sigma", c.achieved}, {"peak_sigma", c.peak}, {"replicate", c.replicate},
                     {"verdict", c.verdict}, {"selected", c.selected}, {"gap_flagged", c.gap_flagged},
                     {"truth_score_p_adjusted", std::isfinite(c.top_score_p) ? json(c.top_score_p) : json(nullptr)},
                     {"simulated", c.simulated}});
  }
  json recall = json::object();
  for (const auto& [m, v] : r.recall) recall[std::to_string(static_cast<int>(m)) + "_sigma"] = v;
  int simulated = 0;
  for (const auto& c : r.cases) simulated += c.simulated;
  return {{"evaluator", r.evaluator}, {"coefficients", r.coefficients}, {"refits", r.refits}, {"simulated", simulated},
          {"data_simulated", r.data_simulated}, {"confusion", {{"truth", r.truth_labels}, {"verdict", r.verdict_labels}, {"counts", r.confusion}}},
          {"recall", recall}, {"false_flag_rate", r.false_flag_rate}, {"wrong_attribution_rate", r.wrong_attribution_rate},
          {"targets", {{"recall_at_2_sigma", ">= 0.8"}, {"false_flag_rate", "<= 0.05"}, {"wrong_attribution_rate", "<= 0.10"}}},
          {"cases", cases}};
}

}  // namespace regocal
