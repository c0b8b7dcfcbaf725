// Stages 7 and 8 of a diagnosis: shrinkage of the gap on held-out targets, for leave-out hold-outs
// (refit on `fit`, predict `predict`) and transfers (another data set's fitted model predicts this
// one's targets), with the absolute errors in physical units.
#include <cmath>
#include <limits>
#include <set>

#include "optimizer/diagnosis/diagnosis_run.hpp"

namespace regocal::detail {

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// A hold-out that cannot be judged (a held-out refit blew up, no transfer source): its reason and
// no numbers.
HoldoutResult not_judged(HoldoutResult hr, const std::string& why) {
  hr.stopped = why;
  hr.chi2_base = hr.chi2_effect = hr.shrinkage = hr.rmse_before_all = hr.rmse_after_all = kNaN;
  hr.unit = "";
  return hr;
}

// The fitted values of one list of a source report ("incumbent", "final_parameters") by name.
std::map<std::string, FittedValue> source_values(const json& src, const char* list) {
  std::map<std::string, FittedValue> v;
  if (src.contains(list) && src.at(list).is_array()) {
    for (const auto& f : src.at(list)) {
      if (f.contains("value") && f.at("value").is_number()) {
        v[f.at("name").get<std::string>()] = {f.at("name").get<std::string>(), f.value("unit", std::string()), f.at("value").get<double>(),
                                               f.contains("stderr") && f.at("stderr").is_number() ? f.at("stderr").get<double>() : kNaN,
                                               f.value("at_bound", false)};
      }
    }
  }
  return v;
}

// The source's base and final values of the transferred parameters into theta_b / theta_e (the
// others keep this diagnosis's incumbent); the base values are recorded in hr.transferred. Returns
// why not, or empty.
std::string take_source_parameters(const TransferSpec& t, const JobSpec& job, const std::map<std::string, FittedValue>& base_src,
                                   const std::map<std::string, FittedValue>& final_src, std::vector<double>& theta_b,
                                   std::vector<double>& theta_e, HoldoutResult& hr) {
  for (const auto& name : t.parameters) {
    size_t k = 0;
    while (job.parameters[k].name != name) ++k;
    auto b = base_src.find(name), e = final_src.find(name);
    if (b == base_src.end() || e == final_src.end()) return "the source report has no fitted value of '" + name + "'";
    theta_b[k] = b->second.value;
    theta_e[k] = e->second.value;
    hr.transferred.push_back(b->second);
  }
  return "";
}

// The effects the source selected, at its fitted values (recorded in hr.transferred). Returns why
// not, or empty.
std::string take_source_effects(const json& src, const EffectLayer& layer, const std::map<std::string, FittedValue>& final_src,
                                EffectValues& values, HoldoutResult& hr) {
  if (!src.contains("selected")) return "";
  for (const auto& n : src.at("selected")) {
    const Effect* eff = layer.effect(n.get<std::string>());
    if (!eff) return "the source selected '" + n.get<std::string>() + "', which this diagnosis's library lacks";
    std::vector<double> p;
    for (const auto& ep : eff->parameters) {
      auto v = final_src.find(eff->name + "." + ep.name);
      if (v == final_src.end()) return "the source report has no fitted value of '" + eff->name + "." + ep.name + "'";
      p.push_back(v->second.value);
      hr.transferred.push_back(v->second);
    }
    values[eff->name] = p;
  }
  return "";
}

}  // namespace

// A held-out refit whose DEM run blows up gives NaN and its message (`stopped`), like an effect's
// refit: the hold-out cannot be judged, the rest of the diagnosis goes on.
double Diagnosis::holdout_chi2(const std::vector<std::string>& effects, const HoldoutSpec& h, Eigen::VectorXd* mean, std::string* stopped) {
  try {
    FitOutcome f = refit(effects, indices(h.fit), "holdout");
    if (mean) *mean = f.prediction.mean;
    return chi2_of(f.z, indices(h.predict));
  } catch (const SimulationError& e) {
    if (options_.cancel && options_.cancel->load()) throw;
    if (stopped) *stopped = std::string("held-out refit stopped: ") + e.what();
    return kNaN;
  }
}

// Stage 7, one leave-out hold-out: the base model against the selected effects.
HoldoutResult Diagnosis::holdout(const HoldoutSpec& h, const std::vector<std::string>& selected) {
  HoldoutResult hr;
  hr.name = h.name;
  hr.predict = h.predict;
  Eigen::VectorXd mb, me;
  hr.chi2_base = holdout_chi2({}, h, &mb, &hr.stopped);
  hr.chi2_effect = selected.empty() || !hr.stopped.empty() ? hr.chi2_base : holdout_chi2(selected, h, &me, &hr.stopped);
  if (!hr.stopped.empty()) return not_judged(hr, hr.stopped);
  if (selected.empty()) me = mb;
  hr.shrinkage = heldout_shrinkage(hr.chi2_effect, hr.chi2_base, static_cast<double>(h.predict.size()));
  summarise_errors(hr, indices(h.predict), mb, me);
  return hr;
}

// Stage 8, one transfer: this data set's targets predicted with the source's base and final models.
HoldoutResult Diagnosis::transfer(const TransferSpec& t, const std::vector<double>& theta) {
  HoldoutResult hr;
  hr.name = t.name;
  hr.kind = "transfer";
  hr.predict = t.predict;
  const json* src = options_.transfer_source;
  if (!src) return not_judged(hr, "no source report given (regocal diagnose --transfer-from REPORT.json)");
  const auto base_src = source_values(*src, "incumbent"), final_src = source_values(*src, "final_parameters");
  std::vector<double> theta_b = theta, theta_e = theta;
  if (auto why = take_source_parameters(t, spec_.job, base_src, final_src, theta_b, theta_e, hr); !why.empty()) return not_judged(hr, why);
  EffectValues values;
  if (auto why = take_source_effects(*src, layer_, final_src, values, hr); !why.empty()) return not_judged(hr, why);
  for (const auto& name : t.parameters) {
    auto e = final_src.find(name);
    hr.transferred.push_back({name + " (final)", e->second.unit, e->second.value, e->second.stderr_, e->second.at_bound});
  }
  progress("transfer", t.name, 2);
  Eigen::VectorXd mb, me;
  try {
    mb = predict(theta_b, {}).mean;
    me = values.empty() && theta_e == theta_b ? mb : predict(theta_e, values).mean;
  } catch (const SimulationError& e) {
    if (options_.cancel && options_.cancel->load()) throw;
    return not_judged(hr, std::string("transfer prediction stopped: ") + e.what());
  }
  const auto rows = indices(t.predict);
  hr.chi2_base = chi2_of(whiten(mb), rows);
  hr.chi2_effect = chi2_of(whiten(me), rows);
  hr.shrinkage = heldout_shrinkage(hr.chi2_effect, hr.chi2_base, static_cast<double>(rows.size()));
  summarise_errors(hr, rows, mb, me);
  return hr;
}

void Diagnosis::summarise_errors(HoldoutResult& hr, const std::vector<size_t>& rows, const Eigen::VectorXd& mb, const Eigen::VectorXd& me) const {
  std::set<std::string> units;
  double sb = 0, se = 0;
  for (size_t i : rows) {
    auto k = static_cast<Eigen::Index>(i);
    double db = mb(k) - measured_(k), de = me(k) - measured_(k);
    hr.rmse_before.push_back(std::abs(db));
    hr.rmse_after.push_back(std::abs(de));
    sb += db * db, se += de * de;
    units.insert(spec_.job.targets[i].unit);
  }
  hr.rmse_before_all = std::sqrt(sb / static_cast<double>(rows.size()));
  hr.rmse_after_all = std::sqrt(se / static_cast<double>(rows.size()));
  hr.unit = units.size() == 1 ? *units.begin() : "mixed";
}

}  // namespace regocal::detail
