#include "optimizer/diagnosis/effects.hpp"

#include <cmath>

#include "optimizer/job_spec.hpp"
#include "optimizer/unit_box.hpp"

namespace regocal {

namespace {

std::string with_material(const std::string& key, const std::string& material) {
  const std::string from = "regolith-regolith";
  auto pos = key.find(from);
  if (pos == std::string::npos) return key;
  return key.substr(0, pos) + material + "-" + material + key.substr(pos + from.size());
}

double covariate(const ObservationContext& ctx, const std::string& name) { return ctx.covariates.at(name); }

// The covariate of the pin-on-disc observation terms.
const char* const kSlidingDistance = "sliding_distance_m";

using Term = std::function<double(const std::vector<double>& p, const ObservationContext& ctx)>;

// An engine-level effect: one amplitude parameter setting config keys; needs DEM runs.
Effect engine_effect(std::string name, std::string description, EffectParameter amplitude, std::vector<EffectKey> keys,
                     std::string separating_experiment) {
  Effect e;
  e.name = std::move(name);
  e.description = std::move(description);
  e.level = "engine";
  e.needs_dem_runs = true;
  e.parameters = {std::move(amplitude)};
  e.keys = std::move(keys);
  e.separating_experiment = std::move(separating_experiment);
  return e;
}

// An observation-level effect: a term added to the targets whose field starts with one of `fields`
// (and that give `covariate`; no covariate: that name a lab operator); no DEM run.
Effect observation_effect(std::string name, std::string description, std::vector<EffectParameter> parameters,
                          std::vector<std::string> fields, std::string covariate_name, Term term, std::string separating_experiment) {
  Effect e;
  e.name = std::move(name);
  e.description = std::move(description);
  e.level = "observation";
  e.needs_dem_runs = false;
  e.parameters = std::move(parameters);
  e.fields = std::move(fields);
  e.covariate = std::move(covariate_name);
  e.needs_operator = e.covariate.empty();
  e.term = std::move(term);
  e.separating_experiment = std::move(separating_experiment);
  return e;
}

// w (reading of the lab's operator - the model's reading) on the same stored heap.
double operator_term(const std::vector<double>& p, const ObservationContext& ctx) {
  const json* other = find_result_field(*ctx.result, "angles_deg." + ctx.lab_operator);
  if (!other || !other->is_number()) return 0.0;
  return p[0] * (other->get<double>() - ctx.value);
}

// A exp(-s / L): a run-in that decays over the sliding distance s.
double decaying_term(const std::vector<double>& p, const ObservationContext& ctx) {
  return p[0] * std::exp(-covariate(ctx, kSlidingDistance) / p[1]);
}

// M (1 - exp(-s / L)): an uptake that saturates over the sliding distance s.
double saturating_term(const std::vector<double>& p, const ObservationContext& ctx) {
  return p[0] * (1.0 - std::exp(-covariate(ctx, kSlidingDistance) / p[1]));
}

// -D (1 - exp(-s / L)): a saturating lift, read as negative wear.
double negative_saturating_term(const std::vector<double>& p, const ObservationContext& ctx) {
  return -p[0] * (1.0 - std::exp(-covariate(ctx, kSlidingDistance) / p[1]));
}

}  // namespace

const Effect* find_effect(const std::vector<Effect>& effects, const std::string& name) {
  for (const auto& e : effects) if (e.name == name) return &e;
  return nullptr;
}

std::vector<Effect> effect_library(const std::string& regolith_material) {
  return {
      // Range: Table 2.9 of the seed (inner rolling friction 0.0-0.5 for a lunar simulant).
      engine_effect("rolling_resistance",
                    "rolling resistance between grains (EPSD type-C torque, engine mu_r): a stand-in for the angularity "
                    "that spheres lack; 0 in a sliding-friction-only base model",
                    {"mu_r", "1", 0.0, 0.0, 0.5, false, false},
                    {{with_material("pairs.regolith-regolith.rolling_friction", regolith_material), 1.0, false}},
                    "the heap read at its apex and its bottom (angles_deg.top vs angles_deg.bottom) or the "
                    "packing of a poured bed: rolling resistance changes the heap's shape and the packing, "
                    "sliding friction mostly the angle"),
      // Range: Table 3.11 (0.01-0.1 mJ/m^2) widened down to the seed's fixed 1e-7 J/m^2 (section 4.4.2).
      engine_effect("cohesion", "JKR surface energy between grains, when the base model fixes it at the seed's 1e-7 J/m^2",
                    {"surface_energy_J_m2", "J/m^2", 1e-7, 1e-7, 1e-4, true, false},
                    {{with_material("pairs.regolith-regolith.surface_energy_J_m2", regolith_material), 1.0, false}},
                    "a cohesion-sensitive low-stress test: the packing fraction of a poured bed (box_settle) "
                    "or the heap's apex angle"),
      engine_effect("polydispersity", "a wider size distribution (more fines): min radius r_min (1 - w), max radius r_max (1 + w)",
                    {"relative_width", "1", 0.0, 0.0, 0.6, false, false},
                    {{"particles.size_distribution.min_radius_m", -1.0, true}, {"particles.size_distribution.max_radius_m", 1.0, true}},
                    "the packing fraction of a poured bed (box_settle): fines fill the pores"),
      // w = 1: the lab's operator exactly; the range extends past it so a fit at 1 is not at a bound.
      observation_effect("repose_operator",
                         "how the angle is read off the heap: the lab's reading (e.g. bottom slope, Table 3.9) against the "
                         "model's h/r read-out (Table 4.10); w interpolates between the two read-outs of the same stored heap",
                         {{"operator_weight", "1", 0.0, -0.5, 1.5, false, false}}, {"angles_deg."}, "", operator_term,
                         "the same heaps read with each operator (no new DEM run)"),
      // Peak 0.35-0.4 against steady 0.2 over the first 8-10 m (sections 4.1-4.3): A up to 0.5, L 0.5-30 m.
      observation_effect("run_in_adhesion", "adhesive PTFE-steel friction before the third body forms: cof(s) = cof_dem + A exp(-s / L)",
                         {{"amplitude", "1", 0.0, 0.0, 0.5, false, false}, {"decay_length_m", "m", 4.0, 0.5, 30.0, true, true}},
                         {"cof"}, kSlidingDistance, decaying_term, "the friction time series over the first 10 m of sliding"),
      // Tables 4.1/4.5: +0.011 g and +0.009 g at R2 and R6 (12 and 36 m) before wear loss dominates.
      observation_effect("embedding", "regolith embedded in the PTFE pin adds mass early: dm(s) = M (1 - exp(-s / L)), a saturating uptake",
                         {{"saturation_mass_g", "g", 0.0, 0.0, 0.05, false, false}, {"uptake_length_m", "m", 10.0, 1.0, 200.0, true, true}},
                         {"predicted_mass_change_g"}, kSlidingDistance, saturating_term,
                         "pin mass change at a run length below 12 m, or the embedded mass measured after cleaning"),
      // Sections 4.1-4.3: lift between 10 and 50 m, up to -0.5 mm (LHS-1) / -0.7 mm (LMS-1). Fields:
      // the simulated window's displacement and its extrapolation to the lab's run lengths.
      observation_effect("third_body_lift",
                         "the particle layer between pin and disc lifts the pin: dz(s) = -D (1 - exp(-s / L)), apparent "
                         "negative wear that grows and saturates",
                         {{"lift_m", "m", 0.0, 0.0, 1.5e-3, false, false}, {"growth_length_m", "m", 10.0, 1.0, 100.0, true, true}},
                         {"pin_displacement_m", "predicted_pin_displacement_m"}, kSlidingDistance, negative_saturating_term,
                         "the pin displacement time series together with the mass change at the same distances"),
  };
}

double effect_key_value(const EffectKey& k, double base_value, double p0) {
  return k.relative ? base_value * (1.0 + k.coefficient * p0) : k.coefficient * p0;
}

void apply_engine_effect(json& config, const Effect& e, double p0) {
  for (const auto& k : e.keys) {
    const json* base = find_result_field(config, k.key);
    if (base) apply_override(config, k.key, json(effect_key_value(k, k.relative ? base->get<double>() : 0.0, p0)));
  }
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

namespace {

UnitInterval interval_of(const EffectParameter& p) { return {p.lower, p.upper, p.log_scale, LogForm::power_of_ratio}; }

}  // namespace

double effect_to_unit(const EffectParameter& p, double value) { return to_unit(interval_of(p), value); }

double effect_from_unit(const EffectParameter& p, double u) { return from_unit(interval_of(p), u); }

}  // namespace regocal
