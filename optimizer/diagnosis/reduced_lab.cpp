#include "optimizer/diagnosis/reduced_lab.hpp"

#include <cmath>

#include "optimizer/job_spec.hpp"
#include "optimizer/random.hpp"

namespace regocal {

namespace {

double number_at(const json& config, const std::string& key, double fallback) {
  const json* v = find_result_field(config, key);
  return v && v->is_number() ? v->get<double>() : fallback;
}

}  // namespace

const ReducedReposeCoefficients& reduced_repose_coefficients(const std::string& set) {
  // The stylised set: chosen by hand to give each effect its own signature (reduced_lab.hpp).
  static const ReducedReposeCoefficients stylised = [] {
    ReducedReposeCoefficients c;
    c.name = "stylised";
    const double deg_per_mJ = 272.61;  // eq 4.2's slope
    c.h_over_r = {-6.0, 1.0, 0.0, 8.0, 0.8 * deg_per_mJ, 2.0, 0.4};
    c.bottom = {0.0, 1.0, 0.0, 12.0, deg_per_mJ, -2.0, 0.4};
    c.top = {-10.0, 1.0, 0.0, 4.0, 1.4 * deg_per_mJ, 5.0, 0.4};
    c.packing = {0.66, 0.0, -0.06, -0.05, -0.4, 0.1, 0.003};
    c.rolling_saturation = 0.2;
    return c;
  }();
  static const ReducedReposeCoefficients engine = [] {
    ReducedReposeCoefficients c;
    c.name = "engine";
    // Fitted by `bench/reduced_lab_signatures.sh fit` to 11 DEM cells x 6 seeds (engine 0.5.0, quick
    // fidelity; bench/data/reduced_lab_signatures.json, docs/diagnosis.md "The reduced model
    // refitted to the engine"). The base of those heaps carries rolling friction 0.3 (spheres without
    // it flow off the plate), so mu_r here is the excess over it.
    // ENGINE_FIT_BEGIN
    c.h_over_r = {20.8644, 0, 11.2503, 9.68983, 93.0592, 5.6651, 1.29062};
    c.bottom = {25.2382, 0, 14.8496, 10.3274, 130.038, -14.4349, 1.83496};
    c.top = {21.692, 0, 11.9461, 9.78087, 80.3993, 0.659832, 2.545};
    c.packing = {0.620729, -0.00166409, -0.0227126, -0.0183574, -0.17266, 0.0402213, 0.00185366};
    c.rolling_saturation = 0.34;
    c.cohesion_exponent = 0.75;
    c.width_exponent = 3;
    // ENGINE_FIT_END
    return c;
  }();
  if (set == "stylised") return stylised;
  if (set == "engine") return engine;
  throw ConfigError("coefficients", "the reduced repose model has the coefficient sets 'stylised' and 'engine', not '" + set + "'");
}

double ReducedReadout::at(double phi, double mu_s, double rolling_term, double cohesion_term, double width_term) const {
  return offset + friction_scale * phi + friction_linear * mu_s + rolling * rolling_term + cohesion * cohesion_term +
         width * width_term;
}

json reduced_lab_result(const json& config, bool seed_scatter) {
  const std::string exp = config.value("experiment", std::string());
  SeededRandom rng(std::hash<std::string>{}(config.dump()));
  auto noise = [&](double sd) { return seed_scatter ? sd * rng.normal() : 0.0; };
  json r = {{"experiment", exp}};
  if (exp == "reduced_repose") {
    const ReducedReposeCoefficients& k = reduced_repose_coefficients(config.value("coefficients", std::string("stylised")));
    double mu_s = number_at(config, "pairs.regolith-regolith.sliding_friction", 0.5);
    double mu_r = number_at(config, "pairs.regolith-regolith.rolling_friction", 0.0);
    double e_mJ = 1e3 * number_at(config, "pairs.regolith-regolith.surface_energy_J_m2", 1e-7);
    double rmin = number_at(config, "particles.size_distribution.min_radius_m", 3.75e-5);
    double rmax = number_at(config, "particles.size_distribution.max_radius_m", 3.75e-5);
    if (!(mu_s >= 0 && mu_r >= 0 && e_mJ >= 0 && rmin > 0 && rmax >= rmin)) {
      throw ConfigError("pairs.regolith-regolith", "reduced repose model needs mu_s, mu_r, E >= 0 and 0 < r_min <= r_max");
    }
    const double rr = 1.0 - std::exp(-mu_r / k.rolling_saturation);
    // Zero at the seed's 1e-7 J/m^2 and for equal radii (exponents of 1: the stylised set's plain terms).
    const double p = k.cohesion_exponent, q = k.width_exponent;
    const double c = p == 1.0 ? e_mJ - 1e-4 : std::pow(e_mJ, p) - std::pow(1e-4, p);
    const double w_rel = (rmax - rmin) / (rmax + rmin);
    const double w = q == 1.0 ? w_rel : std::pow(w_rel, q);
    const double phi = 41.22 / (1.0 + std::exp(-6.11 * (mu_s - 0.12))) + 1.88;  // eq 4.1
    const double bottom = k.bottom.at(phi, mu_s, rr, c, w);
    r["angles_deg"] = {{"bottom", bottom + noise(k.bottom.seed_sd)},
                       {"h_over_r", k.h_over_r.at(phi, mu_s, rr, c, w) + noise(k.h_over_r.seed_sd)},
                       {"top", k.top.at(phi, mu_s, rr, c, w) + noise(k.top.seed_sd)},
                       {"side_left", bottom + 0.3 + noise(k.bottom.seed_sd)},
                       {"side_right", bottom - 0.3 + noise(k.bottom.seed_sd)}};
    r["column_packing_fraction"] = k.packing.at(phi, mu_s, rr, c, w) + noise(k.packing.seed_sd);
    r["coefficients"] = k.name;
    return r;
  }
  if (exp == "reduced_pin_on_disc") {
    double mu_p = number_at(config, "pairs.regolith-ptfe.sliding_friction", 0.5);
    double k = number_at(config, "wear.volume_per_shear_work_m3_J", 1.3e-12);
    if (!(mu_p >= 0 && k >= 0)) throw ConfigError("pairs.regolith-ptfe.sliding_friction", "must be >= 0 (and the wear coefficient too)");
    double cof = 0.05 + 0.4 * mu_p;
    double wr = cof * 12.8;  // J/m
    double scatter = 1.0 + noise(0.02);
    json m = json::object(), d = json::object();
    const char* labels[4] = {"R2", "R6", "R15", "R30"};
    const double s[4] = {12, 36, 90, 180};
    for (int i = 0; i < 4; ++i) {
      m[labels[i]] = -2100.0 * k * wr * s[i] * 1e3 * scatter;
      d[labels[i]] = k * wr * s[i] / 64e-6 * scatter;  // worn height = volume / pin face area
    }
    r["predicted_pin_displacement_m"] = d;
    r["cof_steady"] = cof + noise(0.005);
    r["shear_work_rate_J_per_m"] = {{"full_pin", wr}};
    r["predicted_mass_change_g"] = m;
    r["pin_displacement_m"] = k * wr * 0.01 / 64e-6 * scatter;
    r["wear_coefficient_m3_J"] = k;
    return r;
  }
  throw ConfigError("experiment", "the reduced lab model knows 'reduced_repose' and 'reduced_pin_on_disc', not '" + exp + "'");
}

Evaluation ReducedLabEvaluator::evaluate(const json& config, const RunContext&) {
  ++calls;
  return Evaluation{reduced_lab_result(config, true), false, ""};
}

}  // namespace regocal
