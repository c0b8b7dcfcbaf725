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

json reduced_lab_result(const json& config, bool seed_scatter) {
  const std::string exp = config.value("experiment", std::string());
  SeededRandom rng(std::hash<std::string>{}(config.dump()));
  auto noise = [&](double sd) { return seed_scatter ? sd * rng.normal() : 0.0; };
  json r = {{"experiment", exp}};
  if (exp == "reduced_repose") {
    double mu_s = number_at(config, "pairs.regolith-regolith.sliding_friction", 0.5);
    double mu_r = number_at(config, "pairs.regolith-regolith.rolling_friction", 0.0);
    double e_mJ = 1e3 * number_at(config, "pairs.regolith-regolith.surface_energy_J_m2", 1e-7);
    double rmin = number_at(config, "particles.size_distribution.min_radius_m", 3.75e-5);
    double rmax = number_at(config, "particles.size_distribution.max_radius_m", 3.75e-5);
    if (!(mu_s >= 0 && mu_r >= 0 && e_mJ >= 0 && rmin > 0 && rmax >= rmin)) {
      throw ConfigError("pairs.regolith-regolith", "reduced repose model needs mu_s, mu_r, E >= 0 and 0 < r_min <= r_max");
    }
    double phi = 41.22 / (1.0 + std::exp(-6.11 * (mu_s - 0.12))) + 1.88;  // eq 4.1
    double rr = 1.0 - std::exp(-mu_r / 0.2);
    double c = 272.61 * (e_mJ - 1e-4);
    double w = (rmax - rmin) / (rmax + rmin);
    double bottom = phi + 12 * rr + c - 2 * w;
    r["angles_deg"] = {{"bottom", bottom + noise(0.4)},
                       {"h_over_r", phi - 6 + 8 * rr + 0.8 * c + 2 * w + noise(0.4)},
                       {"top", phi - 10 + 4 * rr + 1.4 * c + 5 * w + noise(0.4)},
                       {"side_left", bottom + 0.3 + noise(0.4)},
                       {"side_right", bottom - 0.3 + noise(0.4)}};
    r["column_packing_fraction"] = 0.66 - 0.06 * mu_s - 0.05 * rr - 0.4 * (e_mJ - 1e-4) + 0.1 * w + noise(0.003);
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
