#include "optimizer/diagnosis/twin_design.hpp"

#include <nlopt.hpp>

#include <algorithm>
#include <cmath>
#include <functional>

#include "optimizer/calibration.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"

namespace regocal {

TwinExactFit::TwinExactFit(const json& twin_spec)
    : spec(parse_diagnosis_spec(twin_spec, ".", JobSpecOptions{false})),
      coefficients(reduced_repose_coefficients(twin_spec.at("job").at("experiments").at("repose").value("coefficients", std::string("stylised")))) {
  for (const auto& t : spec.job.targets) measured.push_back(t.value);
}

void TwinExactFit::model_sigma() {
  std::vector<double> y0 = model({0.45, 0.4, 8e-12}, nullptr, {});
  sigma.clear();
  for (size_t i = 0; i < spec.job.targets.size(); ++i) {
    const auto& t = spec.job.targets[i];
    double sd = t.field == "angles_deg.h_over_r" ? coefficients.h_over_r.seed_sd
                : t.field == "angles_deg.top"       ? coefficients.top.seed_sd
                : t.unit == "deg"                   ? coefficients.bottom.seed_sd
                : t.field == "column_packing_fraction" ? coefficients.packing.seed_sd
                : t.unit == "1"                     ? 0.005
                                                    : 0.02 * std::abs(y0[i]);
    sigma.push_back(std::sqrt(t.sigma * t.sigma + sd * sd / static_cast<double>(spec.seeds)));
  }
}

std::vector<double> TwinExactFit::model(const std::vector<double>& theta, const Effect* eff, const std::vector<double>& p) const {
  std::map<std::string, json> results;
  for (const auto& id : target_experiments(spec.job)) {
    json c = experiment_config(spec.job, id, theta);
    if (eff && eff->level == "engine") apply_engine_effect(c, *eff, p[0]);
    results[id] = reduced_lab_result(c, false);
  }
  std::vector<double> y;
  for (size_t i = 0; i < spec.job.targets.size(); ++i) {
    const auto& t = spec.job.targets[i];
    const json& r = results[t.experiment];
    ObservationContext ctx{&r, t.field, find_result_field(r, t.field)->get<double>(), spec.targets[i].covariates, spec.targets[i].lab_operator};
    double v = ctx.value;
    if (eff && eff->level == "observation" && effect_applies(*eff, ctx)) v += eff->term(p, ctx);
    y.push_back(v);
  }
  return y;
}

const Effect* TwinExactFit::effect(const std::string& name) const {
  for (const auto& e : spec.effects)
    if (e.name == name) return &e;
  return nullptr;
}

double TwinExactFit::best_chi2(const Effect* eff) const {
  const size_t nb = spec.job.parameters.size(), ne = eff ? eff->parameters.size() : 0, d = nb + ne;
  std::function<double(const std::vector<double>&)> f = [&](const std::vector<double>& u) {
    std::vector<double> th, p;
    for (size_t k = 0; k < nb; ++k) th.push_back(from_unit(spec.job.parameters[k], u[k]));
    for (size_t k = 0; k < ne; ++k) p.push_back(effect_from_unit(eff->parameters[k], u[nb + k]));
    std::vector<double> y = model(th, eff, p);
    double c = 0;
    for (size_t i = 0; i < y.size(); ++i) c += std::pow((measured[i] - y[i]) / sigma[i], 2);
    return c;
  };
  double best = 1e300;
  unsigned long h = 1234567;
  for (int s = 0; s < 8; ++s) {  // 8 seeded starts: the chi-square need not be convex over the unit box
    std::vector<double> u(d);
    for (size_t k = 0; k < d; ++k) {
      h = h * 6364136223846793005ULL + 1442695040888963407ULL;
      u[k] = 0.02 + 0.96 * static_cast<double>((h >> 11) % 100000) / 100000.0;
    }
    nlopt::opt o(nlopt::LN_BOBYQA, static_cast<unsigned>(d));
    o.set_lower_bounds(0.0);
    o.set_upper_bounds(1.0);
    o.set_min_objective([](const std::vector<double>& x, std::vector<double>&, void* data) {
      return (*static_cast<std::function<double(const std::vector<double>&)>*>(data))(x);
    }, &f);
    o.set_xtol_rel(1e-8);
    o.set_maxeval(1500);
    double v = 0;
    try {
      o.optimize(u, v);
    } catch (const std::exception&) {
      v = f(u);
    }
    best = std::min(best, v);
  }
  return best;
}

namespace {

// P(chi2_k > t) for a central chi-square with integer k (the closed forms of the regularised
// upper incomplete gamma function at half-integer and integer order).
double central_chi2_survival(double t, int k) {
  if (t <= 0) return 1.0;
  const double x = 0.5 * t;
  double term = 0, sum = 0;
  if (k % 2 == 0) {  // e^-x sum_{i < k/2} x^i / i!
    term = std::exp(-x);
    for (int i = 0; i < k / 2; ++i) {
      sum += term;
      term *= x / (i + 1);
    }
    return sum;
  }
  // erfc(sqrt x) + e^-x sum_{i < (k-1)/2} x^(i+1/2) / Gamma(i + 3/2)
  sum = std::erfc(std::sqrt(x));
  term = std::exp(-x) * std::sqrt(x) / std::tgamma(1.5);
  for (int i = 0; i < (k - 1) / 2; ++i) {
    sum += term;
    term *= x / (i + 1.5);
  }
  return sum;
}

}  // namespace

double noncentral_chi2_survival(double threshold, int dof, double lambda) {
  if (!(dof >= 1) || !(lambda >= 0)) throw std::invalid_argument("noncentral_chi2_survival: dof >= 1 and lambda >= 0");
  // Poisson(lambda / 2) mixture of central chi-squares with dof + 2j degrees of freedom.
  const double half = 0.5 * lambda;
  double weight = std::exp(-half), total = 0, mass = 0;
  for (int j = 0; j < 2000 && mass < 1 - 1e-14; ++j) {
    total += weight * central_chi2_survival(threshold, dof + 2 * j);
    mass += weight;
    weight *= half / (j + 1);
    if (j > half + 50 && weight < 1e-18) break;
  }
  return std::min(1.0, total);
}

std::vector<CandidateMeasurement> candidate_measurements() {
  auto target = [](std::string name, std::string field, double sigma, std::string unit, std::string group, int replicates,
                   std::string lab_operator = "") {
    return TwinExtraTarget{std::move(name), "repose", std::move(field), std::move(unit), sigma, std::move(group), replicates,
                           std::move(lab_operator)};
  };
  return {
      {"poured packing to 0.002", "the poured column's packing (bulk density of a loose fill) replicated to +-0.002 (about 0.4 %)",
       target("poured packing (new, 0.002)", "column_packing_fraction", 0.002, "1", "packing", 6)},
      {"poured packing to 0.001", "the same to +-0.001 (a box_settle bed weighed on a 0.1 g balance, 25 replicates)",
       target("poured packing (new, 0.001)", "column_packing_fraction", 0.001, "1", "packing", 25)},
      {"h/r of 20 more heaps", "the cylinder-lift h/r on 20 more heaps: 1.41 deg / sqrt(20) = 0.32 deg",
       target("repose h/r (new, 20 heaps)", "angles_deg.h_over_r", 0.32, "deg", "repose", 20)},
      {"apex angle to 0.5 deg", "the heap's apex angle read on 4 heaps' photographs: 1.0 / sqrt(4) = 0.5 deg",
       target("repose apex (new)", "angles_deg.top", 0.5, "deg", "repose", 4)},
      {"bottom slope read as the model reads it", "the bottom slope of 10 more heaps compared with the model's own bottom-slope "
       "read-out (not with its h/r): 1.3 deg",
       target("repose bottom (new, model's bottom)", "angles_deg.bottom", 1.3, "deg", "repose", 10)},
  };
}

namespace {

DesignRow design_row(const std::string& name, const std::string& description, const std::string& coefficients, double magnitude,
                     const std::vector<TwinExtraTarget>& extra) {
  DesignRow row{name, description, {}, 0, 0};
  for (const auto& e : effect_library()) {
    TwinExactFit fit(twin_noise_free_spec(e.name, magnitude, coefficients, extra));
    fit.model_sigma();
    DesignEffect d;
    d.effect = e.name;
    d.dof = static_cast<int>(e.parameters.size());
    d.lambda = fit.best_chi2(nullptr);
    d.threshold = 6.0 + d.dof * std::log(static_cast<double>(fit.measured.size()));  // delta BIC >= 6
    d.recall_ceiling = noncentral_chi2_survival(d.threshold, d.dof, d.lambda);
    row.mean_recall_ceiling += d.recall_ceiling;
    row.effects.push_back(d);
  }
  row.mean_recall_ceiling /= static_cast<double>(row.effects.size());
  return row;
}

}  // namespace

DesignRanking rank_measurements(const std::string& coefficients, double magnitude, const std::vector<CandidateMeasurement>& candidates) {
  if (!(magnitude > 0) || !std::isfinite(magnitude)) throw ConfigError("magnitude", "must be a positive number of sigma");
  reduced_repose_coefficients(coefficients);  // an unknown set fails here
  DesignRanking r;
  r.coefficients = coefficients;
  r.magnitude = magnitude;
  r.baseline = design_row("(current design)", "the twin's 20 targets (docs/diagnosis.md, \"Twin design\")", coefficients, magnitude, {});
  for (const auto& c : candidates) {
    DesignRow row = design_row(c.name, c.description, coefficients, magnitude, {c.target});
    row.gain = row.mean_recall_ceiling - r.baseline.mean_recall_ceiling;
    r.candidates.push_back(row);
  }
  std::stable_sort(r.candidates.begin(), r.candidates.end(), [](const DesignRow& a, const DesignRow& b) { return a.gain > b.gain; });
  return r;
}

json to_json(const DesignRanking& r) {
  auto row_json = [](const DesignRow& row) {
    json effects = json::array();
    for (const auto& e : row.effects) {
      effects.push_back({{"effect", e.effect}, {"dof", e.dof}, {"lambda", e.lambda}, {"gain_threshold", e.threshold},
                         {"recall_ceiling", e.recall_ceiling}});
    }
    return json{{"name", row.name}, {"description", row.description}, {"mean_recall_ceiling", row.mean_recall_ceiling},
                {"gain_over_current", row.gain}, {"effects", effects}};
  };
  json rows = json::array();
  for (const auto& c : r.candidates) rows.push_back(row_json(c));
  return {{"coefficients", r.coefficients}, {"magnitude_sigma", r.magnitude}, {"rule", "delta BIC >= 6: gain > 6 + k ln n"},
          {"current", row_json(r.baseline)}, {"candidates", rows}};
}

}  // namespace regocal
