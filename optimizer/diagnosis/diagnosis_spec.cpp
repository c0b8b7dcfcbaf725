// parse_diagnosis_spec: a diagnosis spec read step by step (job, incumbent, target information,
// effects, probes, hold-outs, transfers, settings); every error names its field.
#include <algorithm>
#include <filesystem>

#include "optimizer/diagnosis/diagnosis.hpp"

namespace regocal {

namespace {

// The smallest lower bound a logarithmic effect range may have when its null value is 0.
constexpr double kLogRangeFloor = 1e-12;

using Index = std::map<std::string, size_t>;  // name -> position (job targets or parameters)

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

// A non-empty array of names, each of which must be a key of `known` (job targets or parameters).
std::vector<std::string> names_of(const FieldReader& r, const char* field, const Index& known, const char* what) {
  const json& names = r.raw(field);
  if (!names.is_array() || names.empty()) r.fail(field, std::string("must be a non-empty array of ") + what + " names");
  std::vector<std::string> out;
  for (const auto& n : names) {
    if (!n.is_string() || !known.count(n.get<std::string>())) r.fail(field, std::string("names no ") + what + " of the job: " + n.dump());
    out.push_back(n.get<std::string>());
  }
  return out;
}

// An optional array of objects `key`, each read by `read` and then finished (unknown fields refused).
template <typename T, typename Read>
std::vector<T> read_list(const FieldReader& root, const char* key, const char* what, Read read) {
  std::vector<T> out;
  if (!root.has(key)) return out;
  for (const FieldReader& r : root.objects(key, what)) {
    T item = read(r);
    r.finish();
    out.push_back(item);
  }
  return out;
}

// The base model: the inline job or job_file, its errors re-anchored under "job".
JobSpec read_job(const FieldReader& root, const std::string& base_dir, const JobSpecOptions& options) {
  if (root.has("job") == root.has("job_file")) root.fail("job", "give exactly one of 'job' (inline) or 'job_file'");
  try {
    if (root.has("job")) return parse_job_spec(root.raw("job"), base_dir, options);
    std::string path = root.text("job_file");
    std::filesystem::path p(path);
    if (p.is_relative()) p = std::filesystem::path(base_dir) / p;
    return load_job_spec(p.string(), options);
  } catch (const ConfigError& e) {
    std::string msg = e.what();
    if (!e.field().empty() && msg.rfind("field '" + e.field() + "': ", 0) == 0) msg = msg.substr(e.field().size() + 10);
    throw ConfigError("job" + (e.field().empty() ? std::string() : "." + e.field()), msg);
  }
}

// Observation terms are added to simulated fields; the calibration's closed-form solve of a
// linear parameter would rescale them with the wear coefficient, so the diagnosis searches every
// parameter (logarithmically when positive). A linear parameter keeps its DEM runs at the
// reference (the effect layer scales its dependent fields): the DEM never runs at a large k,
// where the accelerated wear distorts the pin mesh (a pin slice blew up at 52 m/s in the LHS-1
// embedding refit, session 3), and moving k costs no DEM run. Returns each job target's former
// depends_linearly_on.
std::vector<std::string> search_linear_parameters(DiagnosisSpec& spec) {
  std::vector<std::string> linear_of_target;
  for (auto& t : spec.job.targets) linear_of_target.push_back(t.depends_linearly_on), t.depends_linearly_on.clear();
  for (auto& p : spec.job.parameters) {
    if (p.linear) {
      spec.linear.push_back({p.name, p.reference, p.keys});
      p.linear = false;
      p.log_scale = p.lower > 0.0;
    }
  }
  return linear_of_target;
}

// Optional: every parameter of the job inside its bounds.
void read_incumbent(const FieldReader& root, const Index& param_index, DiagnosisSpec& spec) {
  if (!root.has("incumbent")) return;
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

// Group, replicates, covariates and lab operator of the job's targets (group defaults to the experiment).
void read_targets_info(const FieldReader& root, const Index& target_index, const std::vector<std::string>& linear_of_target,
                       DiagnosisSpec& spec) {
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
}

// The library effects the spec asks for ("effects": names or {name, ...} objects; default all),
// with the objects kept by name for adjust_effect.
std::vector<std::string> wanted_effects(const FieldReader& root, const std::vector<Effect>& library, std::map<std::string, json>& adjust) {
  std::vector<std::string> wanted;
  if (!root.has("effects")) {
    for (const auto& e : library) wanted.push_back(e.name);
    return wanted;
  }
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
  return wanted;
}

// An effects[] object's adjustments: its range, the experiments it acts on (returned), and for an
// engine effect its keys.
std::vector<std::string> adjust_effect(const json& a, const DiagnosisSpec& spec, Effect& e) {
  std::vector<std::string> on;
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
  return on;
}

// An engine effect acts on the experiments whose config has every key (unless given); the base
// value of an absolute key is the effect's null. False (with the reason in not_applicable) when it
// acts on none. An experiment it leaves out is named in not_applicable too, with the key its config
// lacks: polydispersity widens a size distribution's min and max radius, which a monodisperse heap
// does not have, and a report that ranks "polydispersity" without saying it never touched the heap
// would be read as the heap's answer.
bool place_engine_effect(DiagnosisSpec& spec, Effect& e, std::vector<std::string> on) {
  std::vector<std::string> left_out;
  if (on.empty()) {
    for (const auto& id : target_experiments(spec.job)) {
      json merged = experiment_config(spec.job, id, std::vector<double>(spec.job.parameters.size(), 0.0));
      std::string missing;
      for (const auto& k : e.keys) {
        const json* v = find_result_field(merged, k.key);
        if (missing.empty() && !(v && v->is_number())) missing = k.key;
      }
      if (missing.empty()) on.push_back(id);
      else left_out.push_back(e.name + " on " + id + ": its config sets no " + missing);
    }
  }
  if (!on.empty()) spec.not_applicable.insert(spec.not_applicable.end(), left_out.begin(), left_out.end());
  if (on.empty()) {
    spec.not_applicable.push_back(e.name + ": no experiment config sets " + e.keys[0].key);
    return false;
  }
  if (!e.keys[0].relative) {
    const auto& base = spec.job.experiments.at(on[0]);
    const json* v = find_result_field(base, e.keys[0].key);
    if (v && v->is_number()) {
      auto& p = e.parameters[0];
      p.null_value = v->get<double>();
      p.lower = std::min(p.lower, p.null_value);
      if (p.log_scale && !(p.lower > 0)) p.lower = kLogRangeFloor;
    }
  }
  spec.effect_experiments[e.name] = on;
  return true;
}

// An observation effect applies when some target has its field (and covariate or lab operator).
bool observation_effect_applies(DiagnosisSpec& spec, const Effect& e) {
  bool any = false;
  for (size_t i = 0; i < spec.job.targets.size(); ++i) any = any || effect_acts_on(spec, e, i);
  if (!any) {
    spec.not_applicable.push_back(e.name + ": no target with a field " + e.fields[0] + "*" +
                                  (e.covariate.empty() ? std::string(" and a lab_operator") : " and covariate " + e.covariate));
  }
  return any;
}

// Effects: the library, optionally restricted and adjusted; those with nothing to act on in this
// job are listed in not_applicable instead.
void read_effects(const FieldReader& root, const std::string& material, DiagnosisSpec& spec) {
  std::vector<Effect> library = effect_library(material);
  std::map<std::string, json> adjust;
  const std::vector<std::string> wanted = wanted_effects(root, library, adjust);
  for (const auto& e0 : library) {
    if (std::find(wanted.begin(), wanted.end(), e0.name) == wanted.end()) continue;
    Effect e = e0;
    std::vector<std::string> on;
    if (adjust.count(e.name)) on = adjust_effect(adjust[e.name], spec, e);
    const bool applies = e.level == "engine" ? place_engine_effect(spec, e, on) : observation_effect_applies(spec, e);
    if (applies) spec.effects.push_back(e);
  }
}

ProbeSpec read_probe(const FieldReader& r, const DiagnosisSpec& spec) {
  ProbeSpec p;
  p.target.name = r.text("name");
  p.target.experiment = r.text("experiment");
  if (!spec.job.experiments.count(p.target.experiment)) r.fail("experiment", "names no experiment of the job");
  p.target.field = r.text("field");
  p.target.sigma = r.number("sigma", positive());
  p.target.unit = r.text("unit");
  p.info = read_target_info(r);
  if (p.info.group.empty()) p.info.group = p.target.experiment;
  return p;
}

HoldoutSpec read_holdout(const FieldReader& r, const Index& target_index) {
  HoldoutSpec h;
  h.name = r.text("name");
  h.fit = names_of(r, "fit", target_index, "target");
  h.predict = names_of(r, "predict", target_index, "target");
  for (const auto& n : h.predict) {
    if (std::find(h.fit.begin(), h.fit.end(), n) != h.fit.end()) r.fail("predict", "target '" + n + "' is also in 'fit'");
  }
  return h;
}

TransferSpec read_transfer(const FieldReader& r, const Index& param_index, const Index& target_index) {
  TransferSpec t;
  t.name = r.text("name");
  t.parameters = names_of(r, "parameters", param_index, "parameter");
  t.predict = names_of(r, "predict", target_index, "target");
  return t;
}

}  // namespace

bool effect_acts_on(const DiagnosisSpec& spec, const Effect& e, size_t target) {
  const auto& t = spec.job.targets[target];
  if (e.level == "engine") {
    const auto& on = spec.effect_experiments.at(e.name);
    return std::find(on.begin(), on.end(), t.experiment) != on.end();
  }
  ObservationContext ctx;
  ctx.field = t.field;
  ctx.covariates = spec.targets[target].covariates;
  ctx.lab_operator = spec.targets[target].lab_operator;
  return effect_applies(e, ctx);
}

DiagnosisSpec parse_diagnosis_spec(const json& root_json, const std::string& base_dir, const JobSpecOptions& options) {
  if (!root_json.is_object()) throw ConfigError("", "a diagnosis spec must be a JSON object");
  FieldReader root(root_json, "", nullptr);
  DiagnosisSpec spec;
  spec.name = root.text("name");
  spec.simulant = root.has("simulant") ? root.text("simulant") : "";
  spec.job = read_job(root, base_dir, options);
  const std::vector<std::string> linear_of_target = search_linear_parameters(spec);

  Index target_index, param_index;
  for (size_t i = 0; i < spec.job.targets.size(); ++i) target_index[spec.job.targets[i].name] = i;
  for (size_t i = 0; i < spec.job.parameters.size(); ++i) param_index[spec.job.parameters[i].name] = i;

  read_incumbent(root, param_index, spec);
  spec.seeds = static_cast<int>(root.integer("seeds", 5, 64, 5));
  spec.first_seed = root.integer("first_seed", 0, 1000000000L, 1);
  std::string material = root.has("regolith_material") ? root.text("regolith_material") : "regolith";
  read_targets_info(root, target_index, linear_of_target, spec);
  read_effects(root, material, spec);
  spec.probes = read_list<ProbeSpec>(root, "probes", "{name, experiment, field, sigma, unit}",
                                     [&](const FieldReader& r) { return read_probe(r, spec); });
  spec.holdouts = read_list<HoldoutSpec>(root, "holdouts", "{name, fit, predict}",
                                         [&](const FieldReader& r) { return read_holdout(r, target_index); });
  spec.transfers = read_list<TransferSpec>(root, "transfers", "{name, parameters, predict}",
                                           [&](const FieldReader& r) { return read_transfer(r, param_index, target_index); });
  spec.max_effects = static_cast<int>(root.integer("max_effects", 0, 3, 3));
  spec.max_refits = static_cast<int>(root.integer("max_refits", 0, 7, 4));
  spec.refit_budget = static_cast<int>(root.integer("refit_budget", 0, 100000, 0));
  spec.polish_steps = static_cast<int>(root.integer("polish_steps", 0, 20, 4));
  spec.alpha = root.number("alpha", closed(1e-6, 0.5), 0.05);
  spec.refits = root.text("refits", {"calibration", "local"}, "calibration");
  spec.polish_incumbent = root.boolean("polish_incumbent", false);
  if (spec.polish_incumbent && spec.incumbent.empty()) {
    root.fail("polish_incumbent", "needs an 'incumbent' (a calibrated base model is always polished)");
  }
  root.finish();
  return spec;
}

DiagnosisSpec load_diagnosis_spec(const std::string& path, const JobSpecOptions& options) {
  json j = load_json_file(path);
  return parse_diagnosis_spec(j, std::filesystem::path(path).parent_path().string(), options);
}

}  // namespace regocal
