#pragma once
// The effect library of the model-gap diagnosis: physical causes a calibrated base model may lack.
// An effect is a small description: parameters with a null value (the effect is absent) and a
// bounded prior range, and what it changes:
//  - level "engine": dotted config keys of the DEM experiments (needs new DEM runs);
//  - level "observation": a term added to a target's simulated value, computed from the stored
//    result and the target's covariates (no DEM run: the read-out or a post-processing law).
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"

namespace regocal {

struct EffectParameter {
  std::string name, unit;
  double null_value = 0.0;       // the value at which the effect is absent
  double lower = 0.0, upper = 1.0;  // bounded prior range
  bool log_scale = false;
  // A shape parameter (a decay length) has no influence while the amplitudes sit at their null:
  // the score test holds it at a few values of its range instead of differentiating it.
  bool shape = false;
};

// Engine-level: key value = relative ? base_value * (1 + coefficient * p) : coefficient * p,
// with p the effect's first parameter.
struct EffectKey {
  std::string key;  // dotted config key
  double coefficient = 1.0;
  bool relative = false;
};

// What an observation term sees of one target.
struct ObservationContext {
  const json* result = nullptr;          // the stored result of the target's experiment
  std::string field;                     // the target's result field
  double value = 0.0;                    // the field's simulated value
  std::map<std::string, double> covariates;  // e.g. sliding_distance_m
  std::string lab_operator;              // repose: how the lab read the angle ("bottom", ...), may be empty
};

struct Effect {
  std::string name, description;
  std::string level;  // "engine" or "observation"
  bool needs_dem_runs = false;
  std::vector<EffectParameter> parameters;
  std::vector<EffectKey> keys;  // engine level
  // Observation level: the term applies to targets whose field starts with one of `fields`
  // (and, when `needs_operator`, that name a lab operator); `covariate` must then be given.
  std::vector<std::string> fields;
  std::string covariate;
  bool needs_operator = false;
  std::function<double(const std::vector<double>& p, const ObservationContext& ctx)> term;
  std::string separating_experiment;  // the measurement that would tell it from the base parameters
};

// The built-in library: rolling_resistance, cohesion, polydispersity (engine level);
// repose_operator, run_in_adhesion, embedding, third_body_lift (observation level).
// `regolith_material` replaces the material name "regolith" in the engine keys.
std::vector<Effect> effect_library(const std::string& regolith_material = "regolith");

// The effect named `name` in `effects`, or nullptr.
const Effect* find_effect(const std::vector<Effect>& effects, const std::string& name);

// The value an engine-level effect's key takes at amplitude p0 (the effect's first parameter), from
// the key's value in the config without the effect (read only for a relative key).
double effect_key_value(const EffectKey& k, double base_value, double p0);

// Sets every key of engine-level effect `e` that `config` has to its value at amplitude p0 (keys the
// config lacks are left out: that experiment does not carry the effect).
void apply_engine_effect(json& config, const Effect& e, double p0);

// True when an observation effect applies to a target (field prefix, operator, covariate present).
bool effect_applies(const Effect& e, const ObservationContext& ctx);

json to_json(const Effect& e);

// Physical value <-> unit coordinate of an effect parameter on its prior range.
double effect_to_unit(const EffectParameter& p, double value);
double effect_from_unit(const EffectParameter& p, double u);

}  // namespace regocal
