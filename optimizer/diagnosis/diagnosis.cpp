#include "optimizer/diagnosis/diagnosis.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <mutex>
#include <set>

#include <Eigen/Dense>

#include "optimizer/calibration.hpp"
#include "optimizer/diagnosis/gap_statistics.hpp"
#include "optimizer/nlopt_search.hpp"

namespace regocal {

namespace {

constexpr const char* kBlock = "_diagnosis";  // pseudo-config block carrying effect values; stripped before the DEM
constexpr const char* kLinearScale = "_linear_scale";  // result block: linear parameter -> value / reference
constexpr double kGroupAlpha = 0.0027;        // two-sided 3-sigma level, Bonferroni-divided by the group count
constexpr double kConfounded = 0.9;

std::string obs_key(size_t i) { return "t" + std::to_string(i); }

// ---------------------------------------------------------------------------------------------
// Spec parsing.

DiagnosisTarget read_target_info(const FieldReader& r) {
  DiagnosisTarget t;
  t.group = r.has("group") ? r.text("group") : "";
  t.replicates = static_cast<int>(r.integer("replicates", 0, 100000, 0));
  if (r.has("covariates")) {
    FieldReader c = r.object("covariates");
    for (const auto& k : c.keys()) t.covariates[k] = c.number(k, Range{});
    c.finish();
  }
  t.lab_operator = r.has("lab_operator") ? r.text("lab_operator", {"h_over_r", "bottom", "top", "side_left", "side_right"}) : "";
  return t;
}

const json* lookup(const json& j, const std::string& dotted) { return find_result_field(j, dotted); }

}  // namespace

namespace {

// A non-empty array of names, each of which must be a key of `known` (job targets or parameters).
std::vector<std::string> names_of(const FieldReader& r, const char* field, const std::map<std::string, size_t>& known, const char* what) {
  const json& names = r.raw(field);
  if (!names.is_array() || names.empty()) r.fail(field, std::string("must be a non-empty array of ") + what + " names");
  std::vector<std::string> out;
  for (const auto& n : names) {
    if (!n.is_string() || !known.count(n.get<std::string>())) r.fail(field, std::string("names no ") + what + " of the job: " + n.dump());
    out.push_back(n.get<std::string>());
  }
  return out;
}

}  // namespace

DiagnosisSpec parse_diagnosis_spec(const json& root_json, const std::string& base_dir, const JobSpecOptions& options) {
  if (!root_json.is_object()) throw ConfigError("", "a diagnosis spec must be a JSON object");
  FieldReader root(root_json, "", nullptr);
  DiagnosisSpec spec;
  spec.name = root.text("name");
  spec.simulant = root.has("simulant") ? root.text("simulant") : "";
  if (root.has("job") == root.has("job_file")) root.fail("job", "give exactly one of 'job' (inline) or 'job_file'");
  try {
    if (root.has("job")) {
      spec.job = parse_job_spec(root.raw("job"), base_dir, options);
    } else {
      std::string path = root.text("job_file");
      std::filesystem::path p(path);
      if (p.is_relative()) p = std::filesystem::path(base_dir) / p;
      spec.job = load_job_spec(p.string(), options);
    }
  } catch (const ConfigError& e) {
    std::string msg = e.what();
    if (!e.field().empty() && msg.rfind("field '" + e.field() + "': ", 0) == 0) msg = msg.substr(e.field().size() + 10);
    throw ConfigError("job" + (e.field().empty() ? std::string() : "." + e.field()), msg);
  }
  // Observation terms are added to simulated fields; the calibration's closed-form solve of a
  // linear parameter would rescale them with the wear coefficient, so the diagnosis searches every
  // parameter (logarithmically when positive). A linear parameter keeps its DEM runs at the
  // reference (the effect layer scales its dependent fields): the DEM never runs at a large k,
  // where the accelerated wear distorts the pin mesh (a pin slice blew up at 52 m/s in the LHS-1
  // embedding refit, session 3), and moving k costs no DEM run.
  std::vector<std::string> linear_of_target;
  for (auto& t : spec.job.targets) linear_of_target.push_back(t.depends_linearly_on), t.depends_linearly_on.clear();
  for (auto& p : spec.job.parameters) {
    if (p.linear) {
      spec.linear.push_back({p.name, p.reference, p.keys});
      p.linear = false;
      p.log_scale = p.lower > 0.0;
    }
  }

  std::map<std::string, size_t> target_index;
  for (size_t i = 0; i < spec.job.targets.size(); ++i) target_index[spec.job.targets[i].name] = i;
  std::map<std::string, size_t> param_index;
  for (size_t i = 0; i < spec.job.parameters.size(); ++i) param_index[spec.job.parameters[i].name] = i;

  if (root.has("incumbent")) {
    FieldReader inc = root.object("incumbent");
    for (const auto& k : inc.keys()) {
      auto it = param_index.find(k);
      if (it == param_index.end()) inc.fail(k, "names no parameter of the job");
      const auto& p = spec.job.parameters[it->second];
      spec.incumbent[k] = inc.number(k, closed(p.lower, p.upper));
    }
    inc.finish();
    for (const auto& p : spec.job.parameters) {
      if (!spec.incumbent.count(p.name)) inc.fail(p.name, "is missing: give every parameter of the job, or no incumbent");
    }
  }
  spec.seeds = static_cast<int>(root.integer("seeds", 5, 64, 5));
  spec.first_seed = root.integer("first_seed", 0, 1000000000L, 1);
  std::string material = root.has("regolith_material") ? root.text("regolith_material") : "regolith";

  spec.targets.assign(spec.job.targets.size(), DiagnosisTarget{});
  if (root.has("targets")) {
    FieldReader tr = root.object("targets");
    for (const auto& k : tr.keys()) {
      auto it = target_index.find(k);
      if (it == target_index.end()) tr.fail(k, "names no target of the job");
      FieldReader one = tr.object(k);
      spec.targets[it->second] = read_target_info(one);
      one.finish();
    }
    tr.finish();
  }
  for (size_t i = 0; i < spec.targets.size(); ++i) {
    if (spec.targets[i].group.empty()) spec.targets[i].group = spec.job.targets[i].experiment;
    spec.targets[i].linear_parameter = linear_of_target[i];
  }

  // Effects: the library, optionally restricted and adjusted.
  std::vector<Effect> library = effect_library(material);
  std::vector<std::string> wanted;
  std::map<std::string, json> adjust;
  if (root.has("effects")) {
    const json& arr = root.raw("effects");
    if (!arr.is_array() || arr.empty()) root.fail("effects", "must be a non-empty array of effect names or {name, ...} objects");
    for (size_t i = 0; i < arr.size(); ++i) {
      std::string field = "effects[" + std::to_string(i) + "]";
      std::string nm;
      if (arr[i].is_string()) nm = arr[i].get<std::string>();
      else if (arr[i].is_object() && arr[i].contains("name") && arr[i]["name"].is_string()) nm = arr[i]["name"].get<std::string>();
      else throw ConfigError(field, "must be an effect name or an object with a 'name'");
      bool known = false;
      std::string names;
      for (const auto& e : library) {
        known = known || e.name == nm;
        names += (names.empty() ? "" : ", ") + e.name;
      }
      if (!known) throw ConfigError(field + (arr[i].is_object() ? ".name" : ""), "unknown effect '" + nm + "'; must be one of " + names);
      wanted.push_back(nm);
      if (arr[i].is_object()) adjust[nm] = arr[i], adjust[nm]["_field"] = field;
    }
  } else {
    for (const auto& e : library) wanted.push_back(e.name);
  }
  const auto exps = target_experiments(spec.job);
  for (const auto& e0 : library) {
    if (std::find(wanted.begin(), wanted.end(), e0.name) == wanted.end()) continue;
    Effect e = e0;
    std::vector<std::string> on;
    if (adjust.count(e.name)) {
      const json& a = adjust[e.name];
      FieldReader r(a, a["_field"].get<std::string>(), nullptr);
      r.text("name");
      (void)r.raw("_field");
      if (r.has("range")) {
        auto b = r.numbers("range", Range{}, 2, 2);
        if (!(b[1] > b[0])) r.fail("range", "must be [lower, upper] with lower < upper");
        if (e.parameters[0].log_scale && !(b[0] > 0)) r.fail("range", "must be positive for this logarithmic parameter");
        e.parameters[0].lower = b[0];
        e.parameters[0].upper = b[1];
      }
      if (r.has("experiments")) {
        const json& xs = r.raw("experiments");
        if (!xs.is_array()) r.fail("experiments", "must be an array of experiment ids");
        for (const auto& x : xs) {
          if (!x.is_string() || !spec.job.experiments.count(x.get<std::string>())) r.fail("experiments", "names no experiment of the job");
          on.push_back(x.get<std::string>());
        }
      }
      if (r.has("keys") && e.level == "engine") {
        const json& ks = r.raw("keys");
        if (!ks.is_array() || ks.empty()) r.fail("keys", "must be a non-empty array of {key, coefficient, relative}");
        e.keys.clear();
        for (size_t k = 0; k < ks.size(); ++k) {
          FieldReader kr(ks[k], r.path_of("keys[" + std::to_string(k) + "]"), nullptr);
          EffectKey ek;
          ek.key = kr.text("key");
          ek.coefficient = kr.number("coefficient", Range{}, 1.0);
          ek.relative = kr.boolean("relative", false);
          kr.finish();
          e.keys.push_back(ek);
        }
      }
      r.finish();
    }
    if (e.level == "engine") {
      // Acts on the experiments whose config has every key; the base value is the effect's null.
      if (on.empty()) {
        for (const auto& id : exps) {
          json merged = experiment_config(spec.job, id, std::vector<double>(spec.job.parameters.size(), 0.0));
          bool all = true;
          for (const auto& k : e.keys) all = all && lookup(merged, k.key) && lookup(merged, k.key)->is_number();
          if (all) on.push_back(id);
        }
      }
      if (on.empty()) {
        spec.not_applicable.push_back(e.name + ": no experiment config sets " + e.keys[0].key);
        continue;
      }
      if (!e.keys[0].relative) {
        const auto& base = spec.job.experiments.at(on[0]);
        const json* v = lookup(base, e.keys[0].key);
        if (v && v->is_number()) {
          auto& p = e.parameters[0];
          p.null_value = v->get<double>();
          p.lower = std::min(p.lower, p.null_value);
          if (p.log_scale && !(p.lower > 0)) p.lower = 1e-12;
        }
      }
      spec.effect_experiments[e.name] = on;
    } else {
      bool any = false;
      for (size_t i = 0; i < spec.job.targets.size(); ++i) {
        ObservationContext ctx;
        ctx.field = spec.job.targets[i].field;
        ctx.covariates = spec.targets[i].covariates;
        ctx.lab_operator = spec.targets[i].lab_operator;
        any = any || effect_applies(e, ctx);
      }
      if (!any) {
        spec.not_applicable.push_back(e.name + ": no target with a field " + e.fields[0] + "*" +
                                      (e.covariate.empty() ? std::string(" and a lab_operator") : " and covariate " + e.covariate));
        continue;
      }
    }
    spec.effects.push_back(e);
  }

  if (root.has("probes")) {
    for (const FieldReader& r : root.objects("probes", "{name, experiment, field, sigma, unit}")) {
      ProbeSpec p;
      p.target.name = r.text("name");
      p.target.experiment = r.text("experiment");
      if (!spec.job.experiments.count(p.target.experiment)) r.fail("experiment", "names no experiment of the job");
      p.target.field = r.text("field");
      p.target.sigma = r.number("sigma", positive());
      p.target.unit = r.text("unit");
      p.info = read_target_info(r);
      if (p.info.group.empty()) p.info.group = p.target.experiment;
      r.finish();
      spec.probes.push_back(p);
    }
  }
  if (root.has("holdouts")) {
    for (const FieldReader& r : root.objects("holdouts", "{name, fit, predict}")) {
      HoldoutSpec h;
      h.name = r.text("name");
      h.fit = names_of(r, "fit", target_index, "target");
      h.predict = names_of(r, "predict", target_index, "target");
      for (const auto& n : h.predict) {
        if (std::find(h.fit.begin(), h.fit.end(), n) != h.fit.end()) r.fail("predict", "target '" + n + "' is also in 'fit'");
      }
      r.finish();
      spec.holdouts.push_back(h);
    }
  }
  if (root.has("transfers")) {
    for (const FieldReader& r : root.objects("transfers", "{name, parameters, predict}")) {
      TransferSpec t;
      t.name = r.text("name");
      t.parameters = names_of(r, "parameters", param_index, "parameter");
      t.predict = names_of(r, "predict", target_index, "target");
      r.finish();
      spec.transfers.push_back(t);
    }
  }
  spec.max_effects = static_cast<int>(root.integer("max_effects", 0, 3, 3));
  spec.max_refits = static_cast<int>(root.integer("max_refits", 0, 7, 4));
  spec.refit_budget = static_cast<int>(root.integer("refit_budget", 0, 100000, 0));
  spec.polish_steps = static_cast<int>(root.integer("polish_steps", 0, 20, 4));
  spec.alpha = root.number("alpha", closed(1e-6, 0.5), 0.05);
  root.finish();
  return spec;
}

DiagnosisSpec load_diagnosis_spec(const std::string& path, const JobSpecOptions& options) {
  json j = load_json_file(path);
  return parse_diagnosis_spec(j, std::filesystem::path(path).parent_path().string(), options);
}

namespace {

// ---------------------------------------------------------------------------------------------
// The effect layer in front of the Evaluator: engine effects become config keys, observation
// effects are added to each target's simulated value, written to result["_obs"]["t<i>"].

struct ObsTarget {
  std::string experiment, field;
  DiagnosisTarget info;
};

using EffectValues = std::map<std::string, std::vector<double>>;  // effect name -> parameter values

class EffectLayer final : public Evaluator {
 public:
  EffectLayer(Evaluator& inner, const DiagnosisSpec& spec, std::vector<ObsTarget> targets)
      : inner_(inner), spec_(spec), targets_(std::move(targets)) {}

  const Effect* effect(const std::string& name) const {
    for (const auto& e : spec_.effects) if (e.name == name) return &e;
    return nullptr;
  }

  // The simulated value of target i from a stored result with the given observation effects.
  double observe(size_t i, const json& result, const EffectValues& values) const {
    const auto& t = targets_[i];
    const json* f = lookup(result, t.field);
    if (!f || !f->is_number()) {
      throw ConfigError("targets", "field '" + t.field + "' is missing from the result of experiment '" + t.experiment + "'");
    }
    double field = f->get<double>();
    if (!t.info.linear_parameter.empty()) {
      // Simulated at the parameter's reference; the result records value / reference (transform).
      const json* scale = lookup(result, std::string(kLinearScale) + "." + t.info.linear_parameter);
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

  json transform(const json& config, std::string& experiment, EffectValues& values, json& scales) const {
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
        const json* v = lookup(c, k.key);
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
        double v = k.coefficient * p[0];
        if (k.relative) {
          const json* base = lookup(c, k.key);
          if (!base || !base->is_number()) throw ConfigError(k.key, "needs a numeric base value for effect '" + name + "'");
          v = base->get<double>() * (1.0 + k.coefficient * p[0]);
        }
        apply_override(c, k.key, json(v));
      }
    }
    return c;
  }

  void finish(Evaluation& ev, const std::string& experiment, const EffectValues& values, const json& scales) {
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

  Evaluation evaluate(const json& config, const RunContext& context) override {
    std::string id;
    EffectValues values;
    json scales;
    json c = transform(config, id, values, scales);
    Evaluation ev = inner_.evaluate(c, context);
    finish(ev, id, values, scales);
    return ev;
  }

  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override {
    std::vector<std::string> ids(configs.size());
    std::vector<EffectValues> values(configs.size());
    std::vector<json> cs, scales(configs.size());
    for (size_t i = 0; i < configs.size(); ++i) cs.push_back(transform(configs[i], ids[i], values[i], scales[i]));
    auto evs = inner_.evaluate_batch(cs, context);
    for (size_t i = 0; i < evs.size(); ++i) finish(evs[i], ids[i], values[i], scales[i]);
    return evs;
  }

  int evaluations = 0, cached = 0;

 private:
  Evaluator& inner_;
  const DiagnosisSpec& spec_;
  std::vector<ObsTarget> targets_;
  mutable std::mutex mutex_;
};

// ---------------------------------------------------------------------------------------------

struct Prediction {
  Eigen::VectorXd mean, sd;                            // over seeds, per target (job + probe targets)
  std::map<std::string, std::vector<json>> results;    // experiment -> result per seed
};

struct FitOutcome {
  std::vector<double> theta;
  EffectValues effects;
  std::vector<FittedValue> effect_fits, base_fits;
  Prediction prediction;
  Eigen::VectorXd z;
  double chi2 = 0;
};

class Diagnosis {
 public:
  Diagnosis(const DiagnosisSpec& spec, Evaluator& evaluator, const DiagnosisOptions& options)
      : spec_(spec), options_(options), layer_(evaluator, spec, obs_targets(spec)) {
    n_ = spec.job.targets.size();
    measured_.resize(static_cast<Eigen::Index>(n_));
    sigma_meas_.resize(static_cast<Eigen::Index>(n_));
    for (size_t i = 0; i < n_; ++i) {
      measured_(static_cast<Eigen::Index>(i)) = spec.job.targets[i].value;
      sigma_meas_(static_cast<Eigen::Index>(i)) = spec.job.targets[i].sigma;
    }
    for (int k = 0; k < spec.seeds; ++k) seeds_.push_back(spec.first_seed + k);
    searched_ = static_cast<int>(spec.job.parameters.size());
  }

  DiagnosisReport run();

 private:
  HoldoutResult transfer(const TransferSpec& t, const std::vector<double>& theta);
  // Absolute errors per predicted target and their RMSE (physical units), base against effect model.
  void summarise_errors(HoldoutResult& hr, const std::vector<size_t>& rows, const Eigen::VectorXd& mb, const Eigen::VectorXd& me) const;
  static std::vector<ObsTarget> obs_targets(const DiagnosisSpec& spec) {
    std::vector<ObsTarget> t;
    for (size_t i = 0; i < spec.job.targets.size(); ++i) t.push_back({spec.job.targets[i].experiment, spec.job.targets[i].field, spec.targets[i]});
    for (const auto& p : spec.probes) t.push_back({p.target.experiment, p.target.field, p.info});
    return t;
  }

  void progress(const std::string& stage, const std::string& message) {
    if (options_.cancel && options_.cancel->load()) throw SimulationError("diagnosis cancelled");
    if (options_.progress) options_.progress({stage, message, layer_.evaluations, layer_.cached});
  }

  json diag_block(const std::string& id, const EffectValues& values) const {
    json b = {{"_experiment", id}};
    for (const auto& [name, p] : values) {
      const Effect* e = layer_.effect(name);
      json o = json::object();
      for (size_t k = 0; k < p.size(); ++k) o[e->parameters[k].name] = p[k];
      b[name] = o;
    }
    return b;
  }

  // DEM means over the seeds (same seeds for every variant: common random numbers).
  Prediction predict(const std::vector<double>& theta, const EffectValues& values) {
    std::vector<json> configs;
    std::vector<std::string> ids;
    for (const auto& id : target_experiments(spec_.job)) {
      for (long s : seeds_) {
        json c = experiment_config(spec_.job, id, theta);
        apply_override(c, spec_.job.noise_seed_key, json(s));
        c[kBlock] = diag_block(id, values);
        configs.push_back(c);
        ids.push_back(id);
      }
    }
    RunContext ctx;
    ctx.threads = options_.threads;
    ctx.cancel = options_.cancel;
    auto evs = layer_.evaluate_batch(configs, ctx);
    Prediction p;
    for (size_t k = 0; k < evs.size(); ++k) p.results[ids[k]].push_back(evs[k].result);
    p.mean = observe_all(p, values, &p.sd);
    return p;
  }

  // Target values (job targets then probes) from stored results, for other observation effects.
  Eigen::VectorXd observe_all(const Prediction& p, const EffectValues& values, Eigen::VectorXd* sd = nullptr) const {
    const size_t m = n_ + spec_.probes.size();
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m));
    if (sd) *sd = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m));
    for (size_t i = 0; i < m; ++i) {
      const std::string& exp = i < n_ ? spec_.job.targets[i].experiment : spec_.probes[i - n_].target.experiment;
      const auto& rs = p.results.at(exp);
      std::vector<double> v;
      for (const auto& r : rs) v.push_back(layer_.observe(i, r, values));
      double mu = 0;
      for (double x : v) mu += x;
      mu /= static_cast<double>(v.size());
      double var = 0;
      for (double x : v) var += (x - mu) * (x - mu);
      var /= std::max<double>(1.0, static_cast<double>(v.size()) - 1.0);
      mean(static_cast<Eigen::Index>(i)) = mu;
      if (sd) (*sd)(static_cast<Eigen::Index>(i)) = std::sqrt(var);
    }
    return mean;
  }

  Eigen::VectorXd sigma_total(size_t rows) const {
    Eigen::VectorXd s(static_cast<Eigen::Index>(rows));
    for (size_t i = 0; i < rows; ++i) {
      auto k = static_cast<Eigen::Index>(i);
      double meas = i < n_ ? sigma_meas_(k) : spec_.probes[i - n_].target.sigma;
      double seed = seed_sd_(k) / std::sqrt(static_cast<double>(seeds_.size()));
      double sur = i < n_ ? sigma_sur_(k) : 0.0;
      s(k) = std::sqrt(meas * meas + seed * seed + sur * sur);
    }
    return s;
  }

  Eigen::VectorXd whiten(const Eigen::VectorXd& mean) const {
    Eigen::VectorXd z(static_cast<Eigen::Index>(n_));
    for (size_t i = 0; i < n_; ++i) {
      auto k = static_cast<Eigen::Index>(i);
      z(k) = (measured_(k) - mean(k)) / sig_(k);
    }
    return z;
  }

  GapMap gap_map(const Prediction& p, int dof_params) const;

  // A point of a fit: base parameters, effect values, its prediction and chi-square over the fit rows.
  struct Point {
    std::vector<double> theta;
    EffectValues values;
    Prediction pred;
    double chi2 = 0;
  };
  Eigen::VectorXd residual(const Prediction& p, const EffectValues& values, const std::vector<size_t>& rows) const {
    Eigen::VectorXd z = whiten(observe_all(p, values));
    Eigen::VectorXd r(static_cast<Eigen::Index>(rows.size()));
    for (size_t i = 0; i < rows.size(); ++i) r(static_cast<Eigen::Index>(i)) = z(static_cast<Eigen::Index>(rows[i]));
    return r;
  }
  struct ObsSlot {
    std::string effect;
    size_t k;
    const EffectParameter* p;
  };
  std::vector<ObsSlot> obs_slots(const std::vector<std::string>& effects) const {
    std::vector<ObsSlot> slots;
    for (const auto& name : effects) {
      const Effect* e = layer_.effect(name);
      if (e->level != "observation") continue;
      for (size_t k = 0; k < e->parameters.size(); ++k) slots.push_back({name, k, &e->parameters[k]});
    }
    return slots;
  }
  void profile_observation(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows) const;
  void polish(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows);
  FitOutcome refit(const std::vector<std::string>& effects, const std::vector<size_t>& fit_targets, const std::string& stage);
  std::vector<size_t> indices(const std::vector<std::string>& names) const {
    std::vector<size_t> out;
    for (const auto& n : names) {
      for (size_t i = 0; i < n_; ++i) if (spec_.job.targets[i].name == n) out.push_back(i);
    }
    return out;
  }
  double chi2_of(const Eigen::VectorXd& z, const std::vector<size_t>& rows) const {
    double c = 0;
    for (size_t i : rows) c += z(static_cast<Eigen::Index>(i)) * z(static_cast<Eigen::Index>(i));
    return c;
  }

  const DiagnosisSpec& spec_;
  const DiagnosisOptions& options_;
  EffectLayer layer_;
  size_t n_ = 0;
  int searched_ = 0;
  Eigen::VectorXd measured_, sigma_meas_, seed_sd_, sigma_sur_, sig_;
  std::vector<long> seeds_;
  // The current model of the greedy selection (the warm start of every refit: the new effect at its null).
  std::vector<double> cur_theta_;
  EffectValues cur_values_;
  Prediction cur_pred_;
};

// Observation-effect parameters act on stored results only: their optimum at a given prediction is
// found exactly (bounded BOBYQA over their unit coordinates, shape parameters started at 3 points of
// their range), with no DEM run.
void Diagnosis::profile_observation(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows) const {
  q.chi2 = residual(q.pred, q.values, rows).squaredNorm();
  const std::vector<ObsSlot> slots = obs_slots(effects);
  if (slots.empty()) return;
  const unsigned d = static_cast<unsigned>(slots.size());
  auto values_at = [&](const std::vector<double>& u) {
    EffectValues v = q.values;
    for (size_t s = 0; s < slots.size(); ++s) v[slots[s].effect][slots[s].k] = effect_from_unit(*slots[s].p, std::clamp(u[s], 0.0, 1.0));
    return v;
  };
  const NloptObjective f = [&](const std::vector<double>& u, std::vector<double>&) {
    return residual(q.pred, values_at(u), rows).squaredNorm();
  };
  std::vector<double> u0(d);
  for (size_t s = 0; s < slots.size(); ++s) u0[s] = std::clamp(effect_to_unit(*slots[s].p, q.values.at(slots[s].effect)[slots[s].k]), 0.0, 1.0);
  std::vector<std::vector<double>> starts = {u0};
  for (double g : {0.15, 0.5, 0.85}) {
    std::vector<double> u = u0;
    bool any = false;
    for (size_t s = 0; s < slots.size(); ++s) {
      if (slots[s].p->shape) u[s] = g, any = true;
      else u[s] = std::max(u[s], 0.05);  // off the null, where a shape parameter has no gradient
    }
    if (any) starts.push_back(u);
  }
  NloptSearch search = unit_box_search(nlopt::LN_BOBYQA, d);
  search.xtol_abs = 1e-7;
  search.max_evaluations = static_cast<int>(300 * d);
  search.reevaluate_after_stop = true;  // roundoff-limited: the point reached is still a valid point
  double best = q.chi2;
  std::vector<double> ub;
  for (auto u : starts) {
    const double v = run_nlopt(search, f, u).value;
    if (v < best) best = v, ub = u;
  }
  if (!ub.empty()) q.values = values_at(ub), q.chi2 = best;
}

// Local polish on the real predictions: Gauss-Newton (chord) steps from a finite-difference
// Jacobian at the start, over the DEM-level coordinates (base parameters, engine effects) jointly
// with the observation parameters, each step bounded to the unit box and accepted only when the
// predicted chi-square falls (else halved twice); observation parameters re-profiled at every point.
void Diagnosis::polish(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows) {
  profile_observation(q, effects, rows);
  if (spec_.polish_steps <= 0) return;
  struct Coord {
    int base;
    std::string effect;
    size_t k;
  };
  std::vector<Coord> coords;
  for (int j = 0; j < searched_; ++j) coords.push_back({j, "", 0});
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    if (e->level == "engine") for (size_t k = 0; k < e->parameters.size(); ++k) coords.push_back({-1, name, k});
  }
  const std::vector<ObsSlot> slots = obs_slots(effects);
  const size_t nd = coords.size(), d = nd + slots.size();
  auto get_u = [&](const Point& p, size_t c) {
    if (c >= nd) {
      const auto& s = slots[c - nd];
      return effect_to_unit(*s.p, p.values.at(s.effect)[s.k]);
    }
    const Coord& x = coords[c];
    if (x.base >= 0) return to_unit(spec_.job.parameters[static_cast<size_t>(x.base)], p.theta[static_cast<size_t>(x.base)]);
    return effect_to_unit(layer_.effect(x.effect)->parameters[x.k], p.values.at(x.effect)[x.k]);
  };
  auto set_u = [&](Point& p, size_t c, double u) {
    u = std::clamp(u, 0.0, 1.0);
    if (c >= nd) {
      const auto& s = slots[c - nd];
      p.values[s.effect][s.k] = effect_from_unit(*s.p, u);
      return;
    }
    const Coord& x = coords[c];
    if (x.base >= 0) p.theta[static_cast<size_t>(x.base)] = from_unit(spec_.job.parameters[static_cast<size_t>(x.base)], u);
    else p.values[x.effect][x.k] = effect_from_unit(layer_.effect(x.effect)->parameters[x.k], u);
  };
  progress("polish", effects.empty() ? std::string("base model") : effects.back());
  Eigen::VectorXd r0 = residual(q.pred, q.values, rows);
  const auto R = static_cast<Eigen::Index>(rows.size());
  Eigen::MatrixXd A(R, static_cast<Eigen::Index>(d));  // d residual / d unit coordinate
  for (size_t c = 0; c < d; ++c) {
    const double u = get_u(q, c);
    const double h = c < nd ? (u + 0.05 <= 1.0 ? 0.05 : -0.05) : (u + 0.02 <= 1.0 ? 0.02 : -0.02);
    Point p = q;
    set_u(p, c, u + h);
    if (c < nd) p.pred = predict(p.theta, p.values);
    A.col(static_cast<Eigen::Index>(c)) = (residual(c < nd ? p.pred : q.pred, p.values, rows) - r0) / h;
  }
  for (int step = 0; step < spec_.polish_steps; ++step) {
    Eigen::VectorXd u0(static_cast<Eigen::Index>(d));
    for (size_t c = 0; c < d; ++c) u0(static_cast<Eigen::Index>(c)) = get_u(q, c);
    // The bounded linear least-squares step: min |r0 + A dx|^2 + 1e-6 |dx|^2 over u0 + dx in the
    // unit box (the small damping picks the shortest step along directions A does not see).
    std::vector<double> x(d, 0.0), lo(d), hi(d);
    for (size_t c = 0; c < d; ++c) lo[c] = -u0(static_cast<Eigen::Index>(c)), hi[c] = 1.0 - u0(static_cast<Eigen::Index>(c));
    const NloptObjective q2 = [&](const std::vector<double>& xv, std::vector<double>& g) {
      Eigen::Map<const Eigen::VectorXd> dxv(xv.data(), static_cast<Eigen::Index>(d));
      Eigen::VectorXd rr = r0 + A * dxv;
      if (!g.empty()) Eigen::Map<Eigen::VectorXd>(g.data(), static_cast<Eigen::Index>(d)) = 2.0 * (A.transpose() * rr + 1e-6 * dxv);
      return rr.squaredNorm() + 1e-6 * dxv.squaredNorm();
    };
    NloptSearch lin;
    lin.algorithm = nlopt::LD_LBFGS;
    lin.lower = lo;
    lin.upper = hi;
    lin.ftol_abs = 1e-10;
    lin.max_evaluations = 2000;
    run_nlopt(lin, q2, x);  // roundoff-limited: x holds the best point reached
    Eigen::VectorXd dx = Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(d));
    if (dx.norm() < 1e-6) break;
    bool moved = false;
    for (double t : {1.0, 0.5, 0.25}) {
      Point p = q;
      for (size_t c = 0; c < d; ++c) set_u(p, c, u0(static_cast<Eigen::Index>(c)) + t * dx(static_cast<Eigen::Index>(c)));
      p.pred = predict(p.theta, p.values);
      profile_observation(p, effects, rows);
      if (p.chi2 < q.chi2 - 1e-6) {
        q = std::move(p);
        moved = true;
        break;
      }
    }
    if (!moved) break;
    r0 = residual(q.pred, q.values, rows);
  }
}

GapMap Diagnosis::gap_map(const Prediction& p, int dof_params) const {
  GapMap g;
  Eigen::VectorXd z = whiten(p.mean);
  std::map<std::string, std::vector<size_t>> groups;
  for (size_t i = 0; i < n_; ++i) {
    auto k = static_cast<Eigen::Index>(i);
    const auto& t = spec_.job.targets[i];
    GapEntry e;
    e.name = t.name, e.experiment = t.experiment, e.field = t.field, e.unit = t.unit, e.group = spec_.targets[i].group;
    e.measured = t.value;
    e.simulated = p.mean(k);
    e.sigma_measurement = t.sigma;
    e.seed_sd = seed_sd_(k);
    e.sigma_seed = seed_sd_(k) / std::sqrt(static_cast<double>(seeds_.size()));
    e.sigma_surrogate = sigma_sur_(k);
    e.sigma_total = sig_(k);
    e.z = z(k);
    e.attribution_weak = spec_.targets[i].replicates < 2;
    g.entries.push_back(e);
    g.chi2 += z(k) * z(k);
    groups[e.group].push_back(i);
  }
  g.dof = std::max(1, static_cast<int>(n_) - dof_params);
  g.p_value = chi2_survival(g.chi2, g.dof);
  g.misfit = g.p_value < spec_.alpha;
  g.group_threshold_p = kGroupAlpha / static_cast<double>(groups.size());
  for (const auto& [name, rows] : groups) {
    GroupFlag f;
    f.name = name;
    f.targets = static_cast<int>(rows.size());
    f.attribution_weak = true;
    for (size_t i : rows) {
      double zi = z(static_cast<Eigen::Index>(i));
      f.chi2 += zi * zi;
      f.max_abs_z = std::max(f.max_abs_z, std::abs(zi));
      f.attribution_weak = f.attribution_weak && g.entries[i].attribution_weak;
    }
    f.p_value = chi2_survival(f.chi2, f.targets);
    f.flagged = f.p_value < g.group_threshold_p;
    g.groups.push_back(f);
  }
  // Residual trends: within each group, z against each covariate (whitened: unit variance, so
  // se(slope) = 1 / sqrt(sum (x - xbar)^2)); flagged at |t| > 3.
  for (const auto& [name, rows] : groups) {
    std::set<std::string> covs;
    for (size_t i : rows) for (const auto& [c, v] : spec_.targets[i].covariates) covs.insert(c);
    for (const auto& c : covs) {
      std::vector<double> x, y;
      for (size_t i : rows) {
        auto it = spec_.targets[i].covariates.find(c);
        if (it != spec_.targets[i].covariates.end()) x.push_back(it->second), y.push_back(z(static_cast<Eigen::Index>(i)));
      }
      if (x.size() < 3) continue;
      double xm = 0, ym = 0;
      for (size_t k = 0; k < x.size(); ++k) xm += x[k], ym += y[k];
      xm /= static_cast<double>(x.size());
      ym /= static_cast<double>(x.size());
      double sxx = 0, sxy = 0;
      for (size_t k = 0; k < x.size(); ++k) sxx += (x[k] - xm) * (x[k] - xm), sxy += (x[k] - xm) * (y[k] - ym);
      if (!(sxx > 0)) continue;
      Trend t;
      t.covariate = c, t.group = name, t.points = static_cast<int>(x.size());
      t.slope = sxy / sxx;
      t.stderr_ = 1.0 / std::sqrt(sxx);
      t.t = t.slope / t.stderr_;
      t.flagged = std::abs(t.t) > 3.0;
      g.trends.push_back(t);
    }
  }
  return g;
}

FitOutcome Diagnosis::refit(const std::vector<std::string>& effects, const std::vector<size_t>& fit_targets, const std::string& stage) {
  JobSpec job = spec_.job;
  job.targets.clear();
  for (size_t i : fit_targets) {
    TargetSpec t = spec_.job.targets[i];
    t.field = "_obs." + obs_key(i);
    t.sigma = sig_(static_cast<Eigen::Index>(i));  // the full sigma_total, as in the gap map
    job.targets.push_back(t);
  }
  auto exps = target_experiments(spec_.job);
  EffectValues null_values;
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    std::vector<double> p;
    for (const auto& ep : e->parameters) {
      p.push_back(ep.null_value);
      ParameterSpec ps;
      ps.name = name + "." + ep.name;
      ps.unit = ep.unit;
      ps.lower = ep.lower, ps.upper = ep.upper, ps.log_scale = ep.log_scale;
      for (const auto& id : exps) ps.keys.push_back({id, std::string(kBlock) + "." + name + "." + ep.name});
      job.parameters.push_back(ps);
    }
    null_values[name] = p;
  }
  for (const auto& id : exps) job.experiments[id][kBlock] = diag_block(id, null_values);
  const int k_extra = static_cast<int>(job.parameters.size() - spec_.job.parameters.size());
  job.budget = spec_.refit_budget > 0 ? spec_.refit_budget : spec_.job.budget + 10 * k_extra * static_cast<int>(exps.size());
  job.noise_seeds = 0;
  CalibrationOptions co;
  co.threads = options_.threads;
  co.cancel = options_.cancel;
  co.check_evaluation = false;
  progress(stage, "refit with " + (effects.empty() ? std::string("no effect") : effects.back()));
  CalibrationResult r = calibrate(job, layer_, co);
  FitOutcome out;
  for (size_t k = 0; k < spec_.job.parameters.size(); ++k) {
    out.theta.push_back(r.parameters[k].value);
    out.base_fits.push_back({r.parameters[k].name, r.parameters[k].unit, r.parameters[k].value, r.parameters[k].stderr_, r.parameters[k].at_bound});
  }
  size_t k = spec_.job.parameters.size();
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    std::vector<double> p;
    for (const auto& ep : e->parameters) {
      const auto& est = r.parameters[k++];
      p.push_back(est.value);
      out.effect_fits.push_back({est.name, est.unit, est.value, est.stderr_, est.at_bound && !ep.shape});
      (void)ep;
    }
    out.effects[name] = p;
  }
  out.prediction = predict(out.theta, out.effects);
  // The surrogate's optimum is one start; the current model with the new effect at its null is the
  // other (a nested model fitted from there cannot end worse than the current one). The better of
  // the two is polished on the real predictions.
  Point a{out.theta, out.effects, out.prediction, 0.0};
  profile_observation(a, effects, fit_targets);
  Point b{cur_theta_, null_values, cur_pred_, 0.0};
  for (const auto& [name, p] : cur_values_) if (b.values.count(name)) b.values[name] = p;
  profile_observation(b, effects, fit_targets);
  Point& best = a.chi2 <= b.chi2 ? a : b;
  polish(best, effects, fit_targets);
  out.theta = best.theta;
  out.effects = best.values;
  out.prediction = best.pred;
  for (size_t j = 0; j < out.base_fits.size(); ++j) {
    const auto& p = spec_.job.parameters[j];
    const double u = to_unit(p, out.theta[j]);
    out.base_fits[j].value = out.theta[j];
    out.base_fits[j].at_bound = u <= 1e-6 || u >= 1.0 - 1e-6;
  }
  size_t f = 0;
  for (const auto& name : effects) {
    const Effect* e = layer_.effect(name);
    for (size_t q = 0; q < e->parameters.size(); ++q, ++f) {
      const auto& ep = e->parameters[q];
      const double v = out.effects[name][q], u = effect_to_unit(ep, v);
      out.effect_fits[f].value = v;
      out.effect_fits[f].at_bound = !ep.shape && (u <= 1e-6 || u >= 1.0 - 1e-6);
    }
  }
  out.z = whiten(observe_all(out.prediction, out.effects));
  out.chi2 = out.z.squaredNorm();
  return out;
}

HoldoutResult Diagnosis::transfer(const TransferSpec& t, const std::vector<double>& theta) {
  HoldoutResult hr;
  hr.name = t.name;
  hr.kind = "transfer";
  hr.predict = t.predict;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto not_run = [&](const std::string& why) {
    hr.stopped = why;
    hr.chi2_base = hr.chi2_effect = hr.shrinkage = hr.rmse_before_all = hr.rmse_after_all = nan;
    return hr;
  };
  const json* src = options_.transfer_source;
  if (!src) return not_run("no source report given (regocal diagnose --transfer-from REPORT.json)");
  auto values_of = [&](const char* list) {
    std::map<std::string, FittedValue> v;
    if (src->contains(list) && src->at(list).is_array()) {
      for (const auto& f : src->at(list)) {
        if (f.contains("value") && f.at("value").is_number()) {
          v[f.at("name").get<std::string>()] = {f.at("name").get<std::string>(), f.value("unit", std::string()), f.at("value").get<double>(),
                                                 f.contains("stderr") && f.at("stderr").is_number() ? f.at("stderr").get<double>() : nan,
                                                 f.value("at_bound", false)};
        }
      }
    }
    return v;
  };
  const auto base_src = values_of("incumbent"), final_src = values_of("final_parameters");
  std::vector<double> theta_b = theta, theta_e = theta;
  for (const auto& name : t.parameters) {
    size_t k = 0;
    while (spec_.job.parameters[k].name != name) ++k;
    auto b = base_src.find(name), e = final_src.find(name);
    if (b == base_src.end() || e == final_src.end()) return not_run("the source report has no fitted value of '" + name + "'");
    theta_b[k] = b->second.value;
    theta_e[k] = e->second.value;
    hr.transferred.push_back(b->second);
  }
  EffectValues values;
  if (src->contains("selected")) {
    for (const auto& n : src->at("selected")) {
      const Effect* eff = layer_.effect(n.get<std::string>());
      if (!eff) return not_run("the source selected '" + n.get<std::string>() + "', which this diagnosis's library lacks");
      std::vector<double> p;
      for (const auto& ep : eff->parameters) {
        auto v = final_src.find(eff->name + "." + ep.name);
        if (v == final_src.end()) return not_run("the source report has no fitted value of '" + eff->name + "." + ep.name + "'");
        p.push_back(v->second.value);
        hr.transferred.push_back(v->second);
      }
      values[eff->name] = p;
    }
  }
  for (const auto& name : t.parameters) {
    auto e = final_src.find(name);
    hr.transferred.push_back({name + " (final)", e->second.unit, e->second.value, e->second.stderr_, e->second.at_bound});
  }
  progress("transfer", t.name);
  Eigen::VectorXd mb, me;
  try {
    mb = predict(theta_b, {}).mean;
    me = values.empty() && theta_e == theta_b ? mb : predict(theta_e, values).mean;
  } catch (const SimulationError& e) {
    if (options_.cancel && options_.cancel->load()) throw;
    return not_run(std::string("transfer prediction stopped: ") + e.what());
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

DiagnosisReport Diagnosis::run() {
  DiagnosisReport rep;
  rep.name = spec_.name;
  rep.simulant = spec_.simulant;
  rep.not_applicable = spec_.not_applicable;
  const size_t m = n_ + spec_.probes.size();
  sigma_sur_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n_));
  seed_sd_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m));
  sig_ = sigma_meas_;

  // 1. Incumbent: given, or the base model calibrated through the existing calibration.
  std::vector<double> theta;
  if (!spec_.incumbent.empty()) {
    for (const auto& p : spec_.job.parameters) theta.push_back(spec_.incumbent.at(p.name));
  } else {
    std::vector<size_t> all(n_);
    for (size_t i = 0; i < n_; ++i) all[i] = i;
    progress("base", "calibrating the base model");
    JobSpec job = spec_.job;
    for (size_t i = 0; i < n_; ++i) job.targets[i].field = "_obs." + obs_key(i);
    for (const auto& id : target_experiments(job)) job.experiments[id][kBlock] = diag_block(id, {});
    CalibrationOptions co;
    co.threads = options_.threads;
    co.cancel = options_.cancel;
    co.check_evaluation = false;
    CalibrationResult r = calibrate(job, layer_, co);
    for (const auto& p : r.parameters) theta.push_back(p.value);
    // The incumbent was placed by the surrogate: its predictive sd at the optimum is part of the gap's uncertainty.
    for (size_t i = 0; i < n_; ++i) sigma_sur_(static_cast<Eigen::Index>(i)) = r.residuals[i].surrogate_sd;
    rep.incumbent_calibrated = true;
  }

  // 2. Seeds at the incumbent: mean, seed-to-seed scatter, sigma_total, gap map.
  progress("seeds", std::to_string(seeds_.size()) + " seeds at the incumbent");
  Prediction base = predict(theta, {});
  seed_sd_ = base.sd;
  Eigen::VectorXd sig_all = sigma_total(m);
  sig_ = sig_all.head(static_cast<Eigen::Index>(n_));
  if (rep.incumbent_calibrated && spec_.polish_steps > 0) {
    // The base model is polished like every refit, so that delta BIC compares two optima (a base
    // fit left short of its optimum credits any effect with the base parameters' own gain).
    std::vector<size_t> rows(n_);
    for (size_t i = 0; i < n_; ++i) rows[i] = i;
    Point q{theta, {}, base, 0.0};
    polish(q, {}, rows);
    if (q.theta != theta) {
      theta = q.theta;
      base = q.pred;
      seed_sd_ = base.sd;
      sig_all = sigma_total(m);
      sig_ = sig_all.head(static_cast<Eigen::Index>(n_));
    }
  }
  for (size_t k = 0; k < theta.size(); ++k) {
    const auto& p = spec_.job.parameters[k];
    rep.incumbent.push_back({p.name, p.unit, theta[k], 0.0, std::abs(to_unit(p, theta[k])) < 1e-6 || std::abs(to_unit(p, theta[k]) - 1) < 1e-6});
  }
  rep.gap_map = gap_map(base, searched_);
  Eigen::VectorXd z = whiten(base.mean);

  // 3. Jacobians in unit coordinates, whitened (rows: job targets then probes).
  progress("jacobian", "base parameters");
  const auto M = static_cast<Eigen::Index>(m);
  Eigen::MatrixXd Jt(M, searched_);
  for (int j = 0; j < searched_; ++j) {
    const auto& p = spec_.job.parameters[static_cast<size_t>(j)];
    double u = to_unit(p, theta[static_cast<size_t>(j)]);
    double h = u + 0.05 <= 1.0 ? 0.05 : -0.05;
    std::vector<double> th = theta;
    th[static_cast<size_t>(j)] = from_unit(p, u + h);
    Prediction q = predict(th, {});
    Jt.col(j) = ((q.mean - base.mean).array() / h / sig_all.array()).matrix();
  }
  // Standard errors of the incumbent: the Gauss-Newton covariance (J'J)^-1 of the whitened target
  // residuals in unit coordinates (sigma_total known, so no residual scaling), mapped to physical
  // units by the local slope of from_unit. A parameter with a share of a direction the targets do
  // not constrain (eigenvalue of J'J below 1e-10 of the largest) gets an infinite error: reported
  // as null, "not determined" in report.md.
  {
    const Eigen::MatrixXd Jn = Jt.topRows(static_cast<Eigen::Index>(n_));
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Jn.transpose() * Jn);
    const Eigen::VectorXd lam = eig.eigenvalues();
    const Eigen::MatrixXd V = eig.eigenvectors();
    const double floor = 1e-10 * std::max(lam.maxCoeff(), 1e-300);
    for (int j = 0; j < searched_; ++j) {
      double var = 0;
      for (Eigen::Index k = 0; k < lam.size(); ++k) {
        const double v2 = V(j, k) * V(j, k);
        if (lam(k) <= floor) {
          if (v2 > 1e-6) var = std::numeric_limits<double>::infinity();
        } else {
          var += v2 / lam(k);
        }
      }
      const auto& p = spec_.job.parameters[static_cast<size_t>(j)];
      const double u0 = to_unit(p, theta[static_cast<size_t>(j)]), du = u0 + 1e-4 <= 1.0 ? 1e-4 : -1e-4;
      const double slope = std::abs(from_unit(p, u0 + du) - from_unit(p, u0)) / std::abs(du);
      rep.incumbent[static_cast<size_t>(j)].stderr_ = std::sqrt(var) * slope;
    }
  }
  // Cross-experiment consistency: a parameter shared by several experiments fitted separately on
  // each experiment's targets (one Gauss-Newton step from the incumbent, other parameters fixed).
  for (int j = 0; j < searched_; ++j) {
    const auto& p = spec_.job.parameters[static_cast<size_t>(j)];
    std::set<std::string> on;
    for (const auto& k : p.keys) on.insert(k.experiment);
    if (on.size() < 2) continue;
    ConsistencyCheck c;
    c.parameter = p.name, c.unit = p.unit;
    std::vector<double> du, se;
    for (const auto& id : on) {
      double jj = 0, jz = 0;
      for (size_t i = 0; i < n_; ++i) {
        if (spec_.job.targets[i].experiment != id) continue;
        double a = Jt(static_cast<Eigen::Index>(i), j);
        jj += a * a, jz += a * z(static_cast<Eigen::Index>(i));
      }
      if (!(jj > 1e-12)) continue;
      du.push_back(jz / jj);
      se.push_back(1.0 / std::sqrt(jj));
      double u0 = to_unit(p, theta[static_cast<size_t>(j)]);
      double v = from_unit(p, std::clamp(u0 + du.back(), -0.5, 1.5));
      c.experiments.push_back(id);
      c.values.push_back(v);
      // Standard error in physical units through the local slope of from_unit.
      c.stderrs.push_back(se.back() * std::abs(from_unit(p, u0 + 1e-4) - from_unit(p, u0)) / 1e-4);
    }
    if (du.size() < 2) continue;
    double wsum = 0, mean = 0;
    for (size_t k = 0; k < du.size(); ++k) wsum += 1 / (se[k] * se[k]), mean += du[k] / (se[k] * se[k]);
    mean /= wsum;
    for (size_t k = 0; k < du.size(); ++k) c.chi2 += (du[k] - mean) * (du[k] - mean) / (se[k] * se[k]);
    c.p_value = chi2_survival(c.chi2, static_cast<double>(du.size() - 1));
    c.consistent = c.p_value >= kGroupAlpha;
    rep.gap_map.consistency.push_back(c);
  }

  // 4. Effect signatures and the projected score test.
  struct Signature {
    Eigen::MatrixXd J;  // all rows (targets + probes)
    ScoreTest test;
    std::vector<double> shape_values;
    std::vector<size_t> amplitudes;    // the effect parameters of J's columns
    std::vector<double> unit_steps, steps;  // their finite-difference steps: unit coordinates, physical
  };
  std::vector<Signature> sigs(spec_.effects.size());
  const Eigen::MatrixXd Jt_n = Jt.topRows(static_cast<Eigen::Index>(n_));
  for (size_t e = 0; e < spec_.effects.size(); ++e) {
    const Effect& eff = spec_.effects[e];
    progress("jacobian", eff.name);
    std::vector<size_t> amp, shape;
    for (size_t k = 0; k < eff.parameters.size(); ++k) (eff.parameters[k].shape ? shape : amp).push_back(k);
    // Shape parameters on a grid of their range (the score is maximised over it; p-value Sidak-adjusted).
    std::vector<double> grid = shape.empty() ? std::vector<double>{0.0} : std::vector<double>{0.15, 0.5, 0.85};
    Signature best;
    best.test.p_value = 2.0;
    for (double g : grid) {
      std::vector<double> null;
      for (const auto& ep : eff.parameters) null.push_back(ep.shape ? effect_from_unit(ep, g) : ep.null_value);
      Eigen::MatrixXd Je(M, static_cast<Eigen::Index>(amp.size()));
      std::vector<double> unit_steps, steps;
      for (size_t a = 0; a < amp.size(); ++a) {
        const auto& ep = eff.parameters[amp[a]];
        double u = effect_to_unit(ep, ep.null_value);
        double h = u + 0.1 <= 1.0 ? 0.1 : -0.1;
        std::vector<double> v = null;
        v[amp[a]] = effect_from_unit(ep, u + h);
        unit_steps.push_back(h);
        steps.push_back(v[amp[a]] - ep.null_value);
        EffectValues ev = {{eff.name, v}};
        Eigen::VectorXd y = eff.level == "engine" ? predict(theta, ev).mean : observe_all(base, ev);
        Je.col(static_cast<Eigen::Index>(a)) = ((y - base.mean).array() / h / sig_all.array()).matrix();
      }
      ScoreTest t = projected_score_test(z, Jt_n, Je.topRows(static_cast<Eigen::Index>(n_)));
      if (t.dof > 0) t.p_value = 1.0 - std::pow(1.0 - t.p_value, static_cast<double>(grid.size()));
      if (t.p_value < best.test.p_value || (best.test.p_value > 1.0)) best = {Je, t, {g}, amp, unit_steps, steps};
    }
    sigs[e] = best;
  }

  // 5. Verdicts: significance (Bonferroni over effects), confounding, separating experiment.
  const double n_eff = static_cast<double>(std::max<size_t>(1, spec_.effects.size()));
  for (size_t e = 0; e < spec_.effects.size(); ++e) {
    const Effect& eff = spec_.effects[e];
    EffectVerdict v;
    v.name = eff.name, v.level = eff.level, v.needs_dem_runs = eff.needs_dem_runs;
    const auto& t = sigs[e].test;
    v.score = t.statistic, v.dof = t.dof, v.p_value = std::min(1.0, t.p_value);
    v.p_adjusted = std::min(1.0, v.p_value * n_eff);
    v.absorbed_fraction = t.absorbed_fraction;
    v.significant = t.dof > 0 && v.p_adjusted < spec_.alpha;
    v.confounded = t.absorbed_fraction > kConfounded;
    v.separating_experiment = eff.separating_experiment;
    for (size_t a = 0; a < sigs[e].amplitudes.size(); ++a) {
      const auto& ep = eff.parameters[sigs[e].amplitudes[a]];
      EffectSensitivity s;
      s.parameter = ep.name, s.unit = ep.unit, s.step = sigs[e].steps[a];
      for (Eigen::Index i = 0; i < M; ++i) {
        const auto k = static_cast<size_t>(i);
        const TargetSpec& ts = k < n_ ? spec_.job.targets[k] : spec_.probes[k - n_].target;
        const double dz = sigs[e].J(i, static_cast<Eigen::Index>(a)) * sigs[e].unit_steps[a];
        s.targets.push_back(ts.name), s.units.push_back(ts.unit);
        s.shift_sigma.push_back(dz), s.shift.push_back(dz * sig_all(i));
      }
      v.sensitivity.push_back(s);
    }
    if (v.confounded && !spec_.probes.empty()) {
      // The probe that, added to the data, leaves the largest part of the signature unabsorbed.
      double best_kappa = t.absorbed_fraction;
      for (size_t q = 0; q < spec_.probes.size(); ++q) {
        std::vector<Eigen::Index> rows;
        for (size_t i = 0; i < n_; ++i) rows.push_back(static_cast<Eigen::Index>(i));
        rows.push_back(static_cast<Eigen::Index>(n_ + q));
        Eigen::MatrixXd A = Jt(rows, Eigen::all), B = sigs[e].J(rows, Eigen::all);
        ScoreTest tq = projected_score_test(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(rows.size())), A, B);
        if (tq.absorbed_fraction < best_kappa - 0.05) {
          best_kappa = tq.absorbed_fraction;
          const auto& pr = spec_.probes[q].target;
          v.separating_experiment = pr.experiment + " " + pr.field + " (" + pr.name + ", sigma " + std::to_string(pr.sigma) + " " +
                                    pr.unit + "): absorbed fraction would drop to " + std::to_string(best_kappa);
        }
      }
    }
    rep.effects.push_back(v);
  }
  // Pairwise distinguishability of the projected signatures.
  {
    Eigen::MatrixXd P = Eigen::MatrixXd::Identity(static_cast<Eigen::Index>(n_), static_cast<Eigen::Index>(n_)) - column_projector(Jt_n);
    for (size_t a = 0; a < spec_.effects.size(); ++a) {
      rep.distinguishability_names.push_back(spec_.effects[a].name);
      std::vector<double> row;
      for (size_t b = 0; b < spec_.effects.size(); ++b) {
        row.push_back(canonical_correlation(P * sigs[a].J.topRows(static_cast<Eigen::Index>(n_)),
                                            P * sigs[b].J.topRows(static_cast<Eigen::Index>(n_))));
      }
      rep.distinguishability.push_back(row);
    }
  }

  // 6. Greedy forward selection by full refits of the significant candidates.
  std::vector<size_t> order(rep.effects.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (rep.effects[a].p_value != rep.effects[b].p_value) return rep.effects[a].p_value < rep.effects[b].p_value;
    return rep.effects[a].score > rep.effects[b].score;
  });
  // Candidates for the full refit: the top `max_refits` by score p-value. The score test is
  // linearised at the incumbent; when the base model is rejected (global chi-square or a flagged
  // group) a nonlinear base model may have absorbed the effect by moving its parameters far
  // (sliding friction up the flat end of the repose law, for rolling resistance), so the top
  // candidates are refitted even without a significant score. Acceptance stays with the refit
  // criteria (delta BIC, held-out shrinkage, groups, bounds).
  bool any_flag = rep.gap_map.misfit;
  for (const auto& g : rep.gap_map.groups) any_flag = any_flag || g.flagged;
  bool any_significant = false;
  for (const auto& v : rep.effects) any_significant = any_significant || v.significant;
  const bool screen_all = any_flag || any_significant;
  std::vector<size_t> candidates;
  for (size_t i : order) {
    const EffectVerdict& v = rep.effects[i];
    bool eligible = v.dof > 0 && (v.significant || screen_all);
    if (eligible && static_cast<int>(candidates.size()) < spec_.max_refits) {
      candidates.push_back(i);
    } else {
      rep.effects[i].reason = !screen_all ? "score test not significant (adjusted p " + std::to_string(v.p_adjusted) + ") and the base model is not rejected"
                              : v.dof == 0 ? "absorbed entirely by the base parameters on this data (no score degrees of freedom)"
                                           : "not among the top " + std::to_string(spec_.max_refits) + " score candidates (adjusted p " + std::to_string(v.p_adjusted) + ")";
    }
  }
  std::vector<size_t> all(n_);
  for (size_t i = 0; i < n_; ++i) all[i] = i;
  const double log_n = std::log(static_cast<double>(n_));
  std::vector<std::string> current;
  double chi2_cur = z.squaredNorm();
  int k_cur = searched_;
  Eigen::VectorXd z_cur = z;
  Prediction pred_cur = base;
  cur_theta_ = theta;
  cur_values_.clear();
  cur_pred_ = base;
  std::vector<FittedValue> final_params = rep.incumbent;
  // Held-out fits of the current model (recomputed after each acceptance).
  // A held-out refit whose DEM run blows up gives NaN and its message (`stopped`), like an effect's
  // refit: the hold-out cannot be judged, the rest of the diagnosis goes on.
  auto holdout_chi2 = [&](const std::vector<std::string>& effects, const HoldoutSpec& h, Eigen::VectorXd* mean,
                          std::string* stopped = nullptr) {
    try {
      FitOutcome f = refit(effects, indices(h.fit), "holdout");
      if (mean) *mean = f.prediction.mean;
      return chi2_of(f.z, indices(h.predict));
    } catch (const SimulationError& e) {
      if (options_.cancel && options_.cancel->load()) throw;
      if (stopped) *stopped = std::string("held-out refit stopped: ") + e.what();
      return std::numeric_limits<double>::quiet_NaN();
    }
  };
  std::map<std::string, double> holdout_cur;
  std::map<std::string, std::string> holdout_stop;  // the current model's held-out refit blew up: why
  std::set<size_t> tried;
  for (int step = 1; step <= spec_.max_effects; ++step) {
    int best = -1;
    FitOutcome best_fit;
    double best_dbic = -1e300;
    for (size_t c : candidates) {
      EffectVerdict& v = rep.effects[c];
      if (std::find(current.begin(), current.end(), v.name) != current.end()) continue;
      std::vector<std::string> with = current;
      with.push_back(v.name);
      // A DEM run of the refit that blows up stops that run with its message (never a silent
      // result); the diagnosis then records the effect as not refittable and goes on with the
      // other candidates instead of losing every evaluation so far. A cancellation still stops all.
      FitOutcome f;
      try {
        f = refit(with, all, "refit");
      } catch (const SimulationError& e) {
        if (options_.cancel && options_.cancel->load()) throw;
        tried.insert(c);
        v.refitted = true;
        v.accepted = false;
        v.reason = std::string("refit stopped: ") + e.what();
        continue;
      }
      tried.insert(c);
      v.refitted = true;
      v.fitted.clear();
      for (const auto& fv : f.effect_fits) if (fv.name.rfind(v.name + ".", 0) == 0) v.fitted.push_back(fv);
      const int k_new = k_cur + static_cast<int>(layer_.effect(v.name)->parameters.size());
      v.delta_bic = (chi2_cur + k_cur * log_n) - (f.chi2 + k_new * log_n);
      v.bic_ok = v.delta_bic >= 6.0;
      v.bounds_ok = true;
      for (const auto& fv : v.fitted) v.bounds_ok = v.bounds_ok && !fv.at_bound;
      // No group worse by more than 1 sigma (rms of its whitened residuals).
      v.groups_ok = true;
      std::map<std::string, std::pair<double, int>> before, after;
      for (size_t i = 0; i < n_; ++i) {
        auto k = static_cast<Eigen::Index>(i);
        auto& b = before[spec_.targets[i].group];
        auto& a = after[spec_.targets[i].group];
        b.first += z_cur(k) * z_cur(k), ++b.second;
        a.first += f.z(k) * f.z(k), ++a.second;
      }
      std::string worse, heldout_stopped;
      for (const auto& [g, b] : before) {
        double rb = std::sqrt(b.first / b.second), ra = std::sqrt(after[g].first / after[g].second);
        if (ra - rb > 1.0) v.groups_ok = false, worse = g;
      }
      v.heldout_ok = true;
      if (v.bic_ok && v.bounds_ok && v.groups_ok && !spec_.holdouts.empty()) {
        double gsum = 0;
        for (const auto& h : spec_.holdouts) {
          if (!holdout_cur.count(h.name)) holdout_cur[h.name] = holdout_chi2(current, h, nullptr, &holdout_stop[h.name]);
          std::string stopped = holdout_stop[h.name];
          double ce = stopped.empty() ? holdout_chi2(with, h, nullptr, &stopped) : 0.0;
          if (!stopped.empty()) heldout_stopped = stopped;
          double gh = stopped.empty() && std::isfinite(holdout_cur[h.name]) ? heldout_shrinkage(ce, holdout_cur[h.name], static_cast<double>(h.predict.size()))
                                                                            : std::numeric_limits<double>::quiet_NaN();
          gsum += gh;
          v.heldout_ok = v.heldout_ok && gh >= 0.0;  // NaN: not judged, not accepted
        }
        v.heldout_shrinkage = gsum / static_cast<double>(spec_.holdouts.size());
        v.heldout_ok = v.heldout_ok && v.heldout_shrinkage > 0.0;
      }
      bool pass = v.bic_ok && v.bounds_ok && v.groups_ok && v.heldout_ok;
      if (!heldout_stopped.empty() && !v.heldout_ok) worse = heldout_stopped;
      v.reason = pass ? "passes: delta BIC " + std::to_string(v.delta_bic)
                      : std::string(!v.bic_ok ? "delta BIC " + std::to_string(v.delta_bic) + " < 6" :
                                    !v.bounds_ok ? "an effect parameter sits at a bound of its prior range" :
                                    !v.groups_ok ? "group '" + worse + "' gets worse by more than 1 sigma" :
                                    !heldout_stopped.empty() ? heldout_stopped : "held-out gap does not shrink");
      if (pass && v.delta_bic > best_dbic) best = static_cast<int>(c), best_dbic = v.delta_bic, best_fit = f;
    }
    if (best < 0) break;
    EffectVerdict& v = rep.effects[static_cast<size_t>(best)];
    v.accepted = true;
    v.step = step;
    current.push_back(v.name);
    chi2_cur = best_fit.chi2;
    k_cur += static_cast<int>(layer_.effect(v.name)->parameters.size());
    z_cur = best_fit.z;
    pred_cur = best_fit.prediction;
    cur_theta_ = best_fit.theta;
    cur_values_ = best_fit.effects;
    cur_pred_ = best_fit.prediction;
    final_params = best_fit.base_fits;
    for (const auto& fv : best_fit.effect_fits) final_params.push_back(fv);
    holdout_cur.clear();
    holdout_stop.clear();
  }
  rep.selected = current;
  rep.final_parameters = final_params;
  rep.gap_map_after = gap_map(pred_cur, k_cur);
  const double nu0 = std::max(1, static_cast<int>(n_) - searched_), nu1 = std::max(1, static_cast<int>(n_) - k_cur);
  const double excess0 = z.squaredNorm() - nu0;
  rep.unattributed_fraction = excess0 > 0 ? std::clamp(std::max(chi2_cur - nu1, 0.0) / excess0, 0.0, 1.0) : 0.0;

  // 7. Shrinkage on the held-out targets: base against the selected model, RMSE in physical units.
  for (const auto& h : spec_.holdouts) {
    HoldoutResult hr;
    hr.name = h.name;
    hr.predict = h.predict;
    Eigen::VectorXd mb, me;
    hr.chi2_base = holdout_chi2({}, h, &mb, &hr.stopped);
    hr.chi2_effect = current.empty() || !hr.stopped.empty() ? hr.chi2_base : holdout_chi2(current, h, &me, &hr.stopped);
    if (!hr.stopped.empty()) {
      hr.chi2_base = hr.chi2_effect = hr.shrinkage = hr.rmse_before_all = hr.rmse_after_all = std::numeric_limits<double>::quiet_NaN();
      hr.unit = "";
      rep.holdouts.push_back(hr);
      continue;
    }
    if (current.empty()) me = mb;
    hr.shrinkage = heldout_shrinkage(hr.chi2_effect, hr.chi2_base, static_cast<double>(h.predict.size()));
    summarise_errors(hr, indices(h.predict), mb, me);
    rep.holdouts.push_back(hr);
  }
  // 8. Transfers: this data set's targets predicted with the source's base and final models.
  for (const auto& t : spec_.transfers) rep.holdouts.push_back(transfer(t, theta));
  // Ranking for the report: accepted first (by step), then by score p-value.
  std::stable_sort(rep.effects.begin(), rep.effects.end(), [](const EffectVerdict& a, const EffectVerdict& b) {
    if (a.accepted != b.accepted) return a.accepted;
    if (a.accepted) return a.step < b.step;
    return a.p_value < b.p_value;
  });
  rep.evaluations = layer_.evaluations;
  rep.cached = layer_.cached;
  return rep;
}

json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json fitted_json(const std::vector<FittedValue>& fs) {
  json a = json::array();
  for (const auto& f : fs) a.push_back({{"name", f.name}, {"unit", f.unit}, {"value", num(f.value)}, {"stderr", num(f.stderr_)}, {"at_bound", f.at_bound}});
  return a;
}

json sensitivity_json(const std::vector<EffectSensitivity>& ss) {
  json a = json::array();
  for (const auto& s : ss) {
    json shifts = json::array();
    for (size_t i = 0; i < s.targets.size(); ++i)
      shifts.push_back({{"target", s.targets[i]}, {"unit", s.units[i]}, {"shift", num(s.shift[i])}, {"shift_sigma", num(s.shift_sigma[i])}});
    a.push_back({{"parameter", s.parameter}, {"unit", s.unit}, {"step", num(s.step)}, {"shifts", shifts}});
  }
  return a;
}

json gap_json(const GapMap& g) {
  json entries = json::array(), groups = json::array(), trends = json::array(), cons = json::array();
  for (const auto& e : g.entries) {
    entries.push_back({{"name", e.name}, {"experiment", e.experiment}, {"field", e.field}, {"unit", e.unit}, {"group", e.group},
                       {"measured", e.measured}, {"simulated", num(e.simulated)}, {"sigma_measurement", e.sigma_measurement},
                       {"seed_sd", num(e.seed_sd)}, {"sigma_seed", num(e.sigma_seed)}, {"sigma_surrogate", num(e.sigma_surrogate)},
                       {"sigma_total", num(e.sigma_total)}, {"z", num(e.z)}, {"attribution_weak", e.attribution_weak}});
  }
  for (const auto& f : g.groups) {
    groups.push_back({{"name", f.name}, {"targets", f.targets}, {"chi2", num(f.chi2)}, {"p_value", num(f.p_value)},
                      {"max_abs_z", num(f.max_abs_z)}, {"flagged", f.flagged}, {"attribution_weak", f.attribution_weak}});
  }
  for (const auto& t : g.trends) {
    trends.push_back({{"covariate", t.covariate}, {"group", t.group}, {"points", t.points}, {"slope_per_unit", num(t.slope)},
                      {"stderr", num(t.stderr_)}, {"t", num(t.t)}, {"flagged", t.flagged}});
  }
  for (const auto& c : g.consistency) {
    cons.push_back({{"parameter", c.parameter}, {"unit", c.unit}, {"experiments", c.experiments}, {"values", c.values},
                    {"stderrs", c.stderrs}, {"chi2", num(c.chi2)}, {"p_value", num(c.p_value)}, {"consistent", c.consistent}});
  }
  return {{"targets", entries}, {"groups", groups}, {"group_flag_p_threshold", g.group_threshold_p},
          {"chi2", num(g.chi2)}, {"dof", g.dof}, {"p_value", num(g.p_value)}, {"misfit", g.misfit},
          {"trends", trends}, {"consistency", cons}};
}

}  // namespace

DiagnosisReport diagnose(const DiagnosisSpec& spec, Evaluator& evaluator, const DiagnosisOptions& options) {
  Diagnosis d(spec, evaluator, options);
  return d.run();
}

json to_json(const DiagnosisReport& r) {
  json effects = json::array();
  for (const auto& v : r.effects) {
    effects.push_back({{"name", v.name}, {"level", v.level}, {"needs_dem_runs", v.needs_dem_runs}, {"score", num(v.score)},
                       {"dof", v.dof}, {"p_value", num(v.p_value)}, {"p_adjusted", num(v.p_adjusted)},
                       {"absorbed_fraction", num(v.absorbed_fraction)}, {"confounded", v.confounded},
                       {"separating_experiment", v.separating_experiment}, {"significant", v.significant},
                       {"refitted", v.refitted}, {"accepted", v.accepted}, {"step", v.step}, {"delta_bic", num(v.delta_bic)},
                       {"heldout_shrinkage", num(v.heldout_shrinkage)},
                       {"criteria", {{"delta_bic_ge_6", v.bic_ok}, {"heldout_gap_shrinks", v.heldout_ok},
                                     {"no_group_worse_by_1_sigma", v.groups_ok}, {"not_at_bound", v.bounds_ok}}},
                       {"reason", v.reason}, {"fitted", fitted_json(v.fitted)}, {"sensitivity", sensitivity_json(v.sensitivity)}});
  }
  json holdouts = json::array();
  for (const auto& h : r.holdouts) {
    holdouts.push_back({{"name", h.name}, {"predict", h.predict}, {"chi2_base", num(h.chi2_base)}, {"chi2_effect", num(h.chi2_effect)},
                        {"shrinkage", num(h.shrinkage)}, {"abs_error_before", h.rmse_before}, {"abs_error_after", h.rmse_after},
                        {"rmse_before", num(h.rmse_before_all)}, {"rmse_after", num(h.rmse_after_all)}, {"unit", h.unit},
                        {"stopped", h.stopped.empty() ? json(nullptr) : json(h.stopped)}, {"kind", h.kind}});
    if (!h.transferred.empty()) holdouts.back()["transferred"] = fitted_json(h.transferred);
  }
  return {{"name", r.name}, {"simulant", r.simulant}, {"incumbent", fitted_json(r.incumbent)},
          {"incumbent_calibrated", r.incumbent_calibrated}, {"gap_map", gap_json(r.gap_map)},
          {"gap_map_after", gap_json(r.gap_map_after)}, {"effects", effects},
          {"distinguishability", {{"effects", r.distinguishability_names}, {"canonical_correlation", r.distinguishability}}},
          {"selected", r.selected}, {"final_parameters", fitted_json(r.final_parameters)},
          {"unattributed_fraction", num(r.unattributed_fraction)}, {"holdouts", holdouts},
          {"not_applicable", r.not_applicable}, {"evaluations", r.evaluations}, {"cached", r.cached}};
}

}  // namespace regocal
