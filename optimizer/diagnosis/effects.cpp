#include "optimizer/diagnosis/effects.hpp"

#include <cmath>

#include "optimizer/job_spec.hpp"

namespace regocal {

namespace {

std::string with_material(const std::string& key, const std::string& material) {
  const std::string from = "regolith-regolith";
  auto pos = key.find(from);
  if (pos == std::string::npos) return key;
  return key.substr(0, pos) + material + "-" + material + key.substr(pos + from.size());
}

double covariate(const ObservationContext& ctx, const std::string& name) { return ctx.covariates.at(name); }

}  // namespace

std::vector<Effect> effect_library(const std::string& regolith_material) {
  std::vector<Effect> lib;
  {
    Effect e;
    e.name = "rolling_resistance";
    e.description = "rolling resistance between grains (EPSD type-C torque, engine mu_r): a stand-in for the angularity "
                    "that spheres lack; 0 in a sliding-friction-only base model";
    e.level = "engine";
    e.needs_dem_runs = true;
    // Range: Table 2.9 of the seed (inner rolling friction 0.0-0.5 for a lunar simulant).
    e.parameters = {{"mu_r", "1", 0.0, 0.0, 0.5, false, false}};
    e.keys = {{with_material("pairs.regolith-regolith.rolling_friction", regolith_material), 1.0, false}};
    e.separating_experiment = "the heap read at its apex and its bottom (angles_deg.top vs angles_deg.bottom) or the "
                              "packing of a poured bed: rolling resistance changes the heap's shape and the packing, "
                              "sliding friction mostly the angle";
    lib.push_back(e);
  }
  {
    Effect e;
    e.name = "cohesion";
    e.description = "JKR surface energy between grains, when the base model fixes it at the seed's 1e-7 J/m^2";
    e.level = "engine";
    e.needs_dem_runs = true;
    // Range: Table 3.11 (0.01-0.1 mJ/m^2) widened down to the seed's fixed 1e-7 J/m^2 (section 4.4.2).
    e.parameters = {{"surface_energy_J_m2", "J/m^2", 1e-7, 1e-7, 1e-4, true, false}};
    e.keys = {{with_material("pairs.regolith-regolith.surface_energy_J_m2", regolith_material), 1.0, false}};
    e.separating_experiment = "a cohesion-sensitive low-stress test: the packing fraction of a poured bed (box_settle) "
                              "or the heap's apex angle";
    lib.push_back(e);
  }
  {
    Effect e;
    e.name = "polydispersity";
    e.description = "a wider size distribution (more fines): min radius r_min (1 - w), max radius r_max (1 + w)";
    e.level = "engine";
    e.needs_dem_runs = true;
    e.parameters = {{"relative_width", "1", 0.0, 0.0, 0.6, false, false}};
    e.keys = {{"particles.size_distribution.min_radius_m", -1.0, true}, {"particles.size_distribution.max_radius_m", 1.0, true}};
    e.separating_experiment = "the packing fraction of a poured bed (box_settle): fines fill the pores";
    lib.push_back(e);
  }
  {
    Effect e;
    e.name = "repose_operator";
    e.description = "how the angle is read off the heap: the lab's reading (e.g. bottom slope, Table 3.9) against the "
                    "model's h/r read-out (Table 4.10); w interpolates between the two read-outs of the same stored heap";
    e.level = "observation";
    e.needs_dem_runs = false;
    // w = 1: the lab's operator exactly; the range extends past it so a fit at 1 is not at a bound.
    e.parameters = {{"operator_weight", "1", 0.0, -0.5, 1.5, false, false}};
    e.fields = {"angles_deg."};
    e.needs_operator = true;
    e.term = [](const std::vector<double>& p, const ObservationContext& ctx) {
      const json* other = find_result_field(*ctx.result, "angles_deg." + ctx.lab_operator);
      if (!other || !other->is_number()) return 0.0;
      return p[0] * (other->get<double>() - ctx.value);
    };
    e.separating_experiment = "the same heaps read with each operator (no new DEM run)";
    lib.push_back(e);
  }
  {
    Effect e;
    e.name = "run_in_adhesion";
    e.description = "adhesive PTFE-steel friction before the third body forms: cof(s) = cof_dem + A exp(-s / L)";
    e.level = "observation";
    e.needs_dem_runs = false;
    // Peak 0.35-0.4 against steady 0.2 over the first 8-10 m (sections 4.1-4.3): A up to 0.5, L 0.5-30 m.
    e.parameters = {{"amplitude", "1", 0.0, 0.0, 0.5, false, false}, {"decay_length_m", "m", 4.0, 0.5, 30.0, true, true}};
    e.fields = {"cof"};
    e.covariate = "sliding_distance_m";
    e.term = [](const std::vector<double>& p, const ObservationContext& ctx) {
      return p[0] * std::exp(-covariate(ctx, "sliding_distance_m") / p[1]);
    };
    e.separating_experiment = "the friction time series over the first 10 m of sliding";
    lib.push_back(e);
  }
  {
    Effect e;
    e.name = "embedding";
    e.description = "regolith embedded in the PTFE pin adds mass early: dm(s) = M (1 - exp(-s / L)), a saturating uptake";
    e.level = "observation";
    e.needs_dem_runs = false;
    // Tables 4.1/4.5: +0.011 g and +0.009 g at R2 and R6 (12 and 36 m) before wear loss dominates.
    e.parameters = {{"saturation_mass_g", "g", 0.0, 0.0, 0.05, false, false}, {"uptake_length_m", "m", 10.0, 1.0, 200.0, true, true}};
    e.fields = {"predicted_mass_change_g"};
    e.covariate = "sliding_distance_m";
    e.term = [](const std::vector<double>& p, const ObservationContext& ctx) {
      return p[0] * (1.0 - std::exp(-covariate(ctx, "sliding_distance_m") / p[1]));
    };
    e.separating_experiment = "pin mass change at a run length below 12 m, or the embedded mass measured after cleaning";
    lib.push_back(e);
  }
  {
    Effect e;
    e.name = "third_body_lift";
    e.description = "the particle layer between pin and disc lifts the pin: dz(s) = -D (1 - exp(-s / L)), apparent "
                    "negative wear that grows and saturates";
    e.level = "observation";
    e.needs_dem_runs = false;
    // Sections 4.1-4.3: lift between 10 and 50 m, up to -0.5 mm (LHS-1) / -0.7 mm (LMS-1).
    e.parameters = {{"lift_m", "m", 0.0, 0.0, 1.5e-3, false, false}, {"growth_length_m", "m", 10.0, 1.0, 100.0, true, true}};
    // The simulated window's displacement and its extrapolation to the lab's run lengths.
    e.fields = {"pin_displacement_m", "predicted_pin_displacement_m"};
    e.covariate = "sliding_distance_m";
    e.term = [](const std::vector<double>& p, const ObservationContext& ctx) {
      return -p[0] * (1.0 - std::exp(-covariate(ctx, "sliding_distance_m") / p[1]));
    };
    e.separating_experiment = "the pin displacement time series together with the mass change at the same distances";
    lib.push_back(e);
  }
  return lib;
}

bool effect_applies(const Effect& e, const ObservationContext& ctx) {
  if (e.level != "observation") return false;
  bool field = false;
  for (const auto& f : e.fields) field = field || ctx.field.rfind(f, 0) == 0;
  if (!field) return false;
  if (e.needs_operator && (ctx.lab_operator.empty() || ctx.field == "angles_deg." + ctx.lab_operator)) return false;
  if (!e.covariate.empty() && !ctx.covariates.count(e.covariate)) return false;
  return true;
}

json to_json(const Effect& e) {
  json params = json::array();
  for (const auto& p : e.parameters) {
    params.push_back({{"name", p.name}, {"unit", p.unit}, {"null", p.null_value}, {"range", {p.lower, p.upper}},
                      {"log_scale", p.log_scale}, {"shape", p.shape}});
  }
  json j = {{"name", e.name}, {"description", e.description}, {"level", e.level}, {"needs_dem_runs", e.needs_dem_runs},
            {"parameters", params}, {"separating_experiment", e.separating_experiment}};
  if (e.level == "engine") {
    json keys = json::array();
    for (const auto& k : e.keys) keys.push_back({{"key", k.key}, {"coefficient", k.coefficient}, {"relative", k.relative}});
    j["keys"] = keys;
  } else {
    j["fields"] = e.fields;
    if (!e.covariate.empty()) j["covariate"] = e.covariate;
  }
  return j;
}

double effect_to_unit(const EffectParameter& p, double value) {
  if (p.log_scale) return std::log(value / p.lower) / std::log(p.upper / p.lower);
  return (value - p.lower) / (p.upper - p.lower);
}

double effect_from_unit(const EffectParameter& p, double u) {
  if (p.log_scale) return p.lower * std::pow(p.upper / p.lower, u);
  return p.lower + u * (p.upper - p.lower);
}

}  // namespace regocal
