#pragma once
// The effect layer of the diagnosis, an Evaluator decorator in front of the real one: a config
// carries the effect values in a pseudo-block (`_diagnosis`) that the layer strips before the DEM
// sees it; engine effects become config keys, linear parameters run at their reference (their
// dependent fields are scaled instead), and observation effects are added to each target's
// simulated value, written to result["_obs"]["t<i>"] for the calibration to read as a field.
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "optimizer/diagnosis/diagnosis.hpp"  // the Evaluator seam, DiagnosisSpec

namespace regocal::detail {

constexpr const char* kBlock = "_diagnosis";           // pseudo-config block carrying effect values; stripped before the DEM
constexpr const char* kLinearScale = "_linear_scale";  // result block: linear parameter -> value / reference

// The result field of target (or probe) i with the observation effects applied: "_obs.t<i>".
std::string obs_key(size_t i);

// What the layer observes of one target or probe.
struct ObsTarget {
  std::string experiment, field;
  DiagnosisTarget info;
};

using EffectValues = std::map<std::string, std::vector<double>>;  // effect name -> parameter values

class EffectLayer final : public Evaluator {
 public:
  EffectLayer(Evaluator& inner, const DiagnosisSpec& spec, std::vector<ObsTarget> targets)
      : inner_(inner), spec_(spec), targets_(std::move(targets)) {}

  // The spec's effect of that name, or null.
  const Effect* effect(const std::string& name) const;

  // The simulated value of target i from a stored result with the given observation effects.
  double observe(size_t i, const json& result, const EffectValues& values) const;

  Evaluation evaluate(const json& config, const RunContext& context) override;
  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override;

  int evaluations = 0, cached = 0;

 private:
  // The config the inner evaluator runs: the block stripped, effect keys and linear references
  // applied; `experiment`, `values` and `scales` receive what finish() needs.
  json transform(const json& config, std::string& experiment, EffectValues& values, json& scales) const;
  void finish(Evaluation& ev, const std::string& experiment, const EffectValues& values, const json& scales);

  Evaluator& inner_;
  const DiagnosisSpec& spec_;
  std::vector<ObsTarget> targets_;
  mutable std::mutex mutex_;
};

}  // namespace regocal::detail
