#include "optimizer/diagnosis/effect_layer.hpp"

#include <algorithm>

namespace regocal::detail {

std::string obs_key(size_t i) {
  // Appended rather than `"t" + to_string(i)`, which GCC 12 at -O3 warns about (-Wrestrict, a
  // false positive of its string-concatenation inlining).
  std::string key = "t";
  key += std::to_string(i);
  return key;
}

const Effect* EffectLayer::effect(const std::string& name) const {
  return find_effect(spec_.effects, name);
}

double EffectLayer::observe(size_t i, const json& result, const EffectValues& values) const {
  const auto& t = targets_[i];
  const json* f = find_result_field(result, t.field);
  if (!f || !f->is_number()) {
    throw ConfigError("targets", "field '" + t.field + "' is missing from the result of experiment '" + t.experiment + "'");
  }
  double field = f->get<double>();
  if (!t.info.linear_parameter.empty()) {
    // Simulated at the parameter's reference; the result records value / reference (transform).
    const json* scale = find_result_field(result, std::string(kLinearScale) + "." + t.info.linear_parameter);
    if (scale && scale->is_number()) field *= scale->get<double>();
  }
  ObservationContext ctx{&result, t.field, field, t.info.covariates, t.info.lab_operator};
  double v = ctx.value;
  for (const auto& [name, p] : values) {
    const Effect* e = effect(name);
    if (e && e->level == "observation" && effect_applies(*e, ctx)) v += e->term(p, ctx);
  }
  return v;
}

json EffectLayer::transform(const json& config, std::string& experiment, EffectValues& values, json& scales) const {
  json c = config;
  experiment.clear();
  values.clear();
  scales = json::object();
  auto it = c.find(kBlock);
  if (it == c.end()) return c;
  json block = *it;
  c.erase(kBlock);
  experiment = block.value("_experiment", std::string());
  // Linear parameters: the DEM runs at the reference; the dependent fields are scaled in observe().
  for (const auto& lp : spec_.linear) {
    for (const auto& k : lp.keys) {
      if (k.experiment != experiment) continue;
      const json* v = find_result_field(c, k.key);
      if (!v || !v->is_number()) throw ConfigError(k.key, "needs a numeric value for linear parameter '" + lp.name + "'");
      scales[lp.name] = v->get<double>() / lp.reference;
      apply_override(c, k.key, json(lp.reference));
    }
  }
  for (auto& [name, params] : block.items()) {
    if (name == "_experiment") continue;
    const Effect* e = effect(name);
    if (!e) throw ConfigError(std::string(kBlock) + "." + name, "unknown effect");
    std::vector<double> p;
    for (const auto& ep : e->parameters) p.push_back(params.at(ep.name).get<double>());
    values[name] = p;
    if (e->level != "engine") continue;
    const auto& on = spec_.effect_experiments.at(name);
    if (std::find(on.begin(), on.end(), experiment) == on.end()) continue;
    for (const auto& k : e->keys) {
      double base_value = 0.0;
      if (k.relative) {
        const json* base = find_result_field(c, k.key);
        if (!base || !base->is_number()) throw ConfigError(k.key, "needs a numeric base value for effect '" + name + "'");
        base_value = base->get<double>();
      }
      apply_override(c, k.key, json(effect_key_value(k, base_value, p[0])));
    }
  }
  return c;
}

void EffectLayer::finish(Evaluation& ev, const std::string& experiment, const EffectValues& values, const json& scales) {
  if (!scales.empty()) ev.result[kLinearScale] = scales;
  json obs = json::object();
  for (size_t i = 0; i < targets_.size(); ++i) {
    if (targets_[i].experiment == experiment) obs[obs_key(i)] = observe(i, ev.result, values);
  }
  ev.result["_obs"] = obs;
  std::lock_guard<std::mutex> lock(mutex_);
  ++evaluations;
  if (ev.cached) ++cached;
}

Evaluation EffectLayer::evaluate(const json& config, const RunContext& context) {
  std::string id;
  EffectValues values;
  json scales;
  json c = transform(config, id, values, scales);
  Evaluation ev = inner_.evaluate(c, context);
  finish(ev, id, values, scales);
  return ev;
}

std::vector<Evaluation> EffectLayer::evaluate_batch(const std::vector<json>& configs, const RunContext& context) {
  std::vector<std::string> ids(configs.size());
  std::vector<EffectValues> values(configs.size());
  std::vector<json> cs, scales(configs.size());
  for (size_t i = 0; i < configs.size(); ++i) cs.push_back(transform(configs[i], ids[i], values[i], scales[i]));
  auto evs = inner_.evaluate_batch(cs, context);
  for (size_t i = 0; i < evs.size(); ++i) finish(evs[i], ids[i], values[i], scales[i]);
  return evs;
}

}  // namespace regocal::detail
