#include "optimizer/job_spec.hpp"

#include <cmath>
#include <filesystem>
#include <set>

#include "engine/evaluator/evaluator.hpp"

namespace regocal {

namespace {


// Finds a dotted key in a config; a pair `pairs.a-b` also matches `pairs.b-a` (as apply_override does).
const json* find_config_key(const json& config, const std::string& dotted) {
  auto parts = split_dotted_key(dotted);
  const json* node = &config;
  for (size_t i = 0; i < parts.size(); ++i) {
    if (!node->is_object() || parts[i].empty()) return nullptr;
    auto it = node->find(parts[i]);
    if (it == node->end() && i == 1 && parts[0] == "pairs") {
      auto dash = parts[i].find('-');
      if (dash != std::string::npos) it = node->find(parts[i].substr(dash + 1) + "-" + parts[i].substr(0, dash));
    }
    if (it == node->end()) return nullptr;
    node = &*it;
  }
  return node;
}

void apply_object_overrides(json& config, const json& overrides) {
  for (auto it = overrides.begin(); it != overrides.end(); ++it) apply_override(config, it.key(), it.value());
}

json merged_config(const JobSpec& spec, const std::string& id, bool cheap = false) {
  json c = spec.experiments.at(id);
  if (auto f = spec.fixed.find(id); f != spec.fixed.end()) apply_object_overrides(c, f->second);
  for (const auto& h : spec.held) {
    for (const auto& k : h.keys) {
      if (k.experiment == id) apply_override(c, k.key, h.value);
    }
  }
  if (auto f = spec.fidelity.find(id); f != spec.fidelity.end()) apply_object_overrides(c, f->second);
  if (cheap) apply_object_overrides(c, spec.cheap_fidelity.experiments.at(id));
  return c;
}

std::map<std::string, json> read_overrides(const FieldReader& root, const std::string& key, const JobSpec& spec) {
  std::map<std::string, json> out;
  if (!root.has(key)) return out;
  FieldReader r = root.object(key);
  for (const auto& id : r.keys()) {
    const json& v = r.raw(id);
    if (!spec.experiments.count(id)) r.fail(id, "names no experiment of this job; experiments are the keys of 'experiments'");
    if (!v.is_object()) r.fail(id, "must be an object of dotted.key: value overrides");
    for (auto it = v.begin(); it != v.end(); ++it) {
      auto parts = split_dotted_key(it.key());
      if (std::find(parts.begin(), parts.end(), "") != parts.end()) {
        r.fail(id + "." + it.key(), "is not a valid dotted key");
      }
    }
    out[id] = v;
  }
  return out;
}

// A key of experiment `id`: in its merged config, or else in its canonical form (defaults
// resolved) when the engine knows the experiment; null when neither has it. `merged` must outlive
// the pointer.
const json* find_job_key(const json& merged, const std::map<std::string, json>& canonical, const std::string& id,
                         const std::string& key) {
  const json* v = find_config_key(merged, key);
  auto c = canonical.find(id);
  if (!v && c != canonical.end()) v = find_config_key(c->second, key);
  return v;
}

// Experiments: inline configs or {"config_file": path relative to the job file}.
void read_experiments(const FieldReader& root, const std::string& base_dir, JobSpec& spec) {
  FieldReader ex = root.object("experiments");
  if (ex.keys().empty()) root.fail("experiments", "must name at least one experiment");
  for (const auto& id : ex.keys()) {
    FieldReader e = ex.object(id);
    json config;
    if (e.has("config_file")) {
      std::string file = e.text("config_file");
      e.finish();
      std::filesystem::path p(file);
      if (p.is_relative()) p = std::filesystem::path(base_dir) / p;
      try {
        config = load_json_file(p.string());
      } catch (const ConfigError& err) {
        throw ConfigError(e.path_of("config_file"), err.what());
      }
    } else {
      config = ex.raw(id);
    }
    if (!config.is_object() || !config.contains("experiment") || !config["experiment"].is_string()) {
      throw ConfigError(ex.path_of(id) + ".experiment", "is required (the engine experiment name, a string)");
    }
    spec.experiments[id] = config;
  }
}

// One {experiment, key} of a parameter: the key must exist and be a number in that experiment's
// config; a linear parameter takes its reference k0 from the first positive value.
ParameterKey read_parameter_key(const FieldReader& kr, const JobSpec& spec, const std::map<std::string, json>& canonical,
                                ParameterSpec& ps) {
  ParameterKey pk;
  pk.experiment = kr.text("experiment");
  pk.key = kr.text("key");
  kr.finish();
  if (!spec.experiments.count(pk.experiment)) kr.fail("experiment", "names no experiment of this job ('" + pk.experiment + "')");
  const json merged = merged_config(spec, pk.experiment);
  const json* v = find_job_key(merged, canonical, pk.experiment, pk.key);
  if (!v) {
    kr.fail("key", "'" + pk.key + "' does not exist in the config of experiment '" + pk.experiment + "'" +
                       (canonical.count(pk.experiment) ? " (checked against its canonical form)" : ""));
  }
  if (!v->is_number()) kr.fail("key", "'" + pk.key + "' is not a number in the config of experiment '" + pk.experiment + "'");
  if (ps.linear && ps.reference == 0.0 && v->get<double>() > 0.0) ps.reference = v->get<double>();
  return pk;
}

// Parameters: names unique, bounds ordered, keys that exist; a linear parameter's reference k0.
void read_parameters(const FieldReader& root, JobSpec& spec, const std::map<std::string, json>& canonical) {
  std::set<std::string> names;
  for (const FieldReader& p : root.objects("parameters", "parameter objects", 1)) {
    ParameterSpec ps;
    ps.name = p.text("name");
    if (!names.insert(ps.name).second) p.fail("name", "parameter '" + ps.name + "' is defined twice");
    ps.unit = p.text("unit");
    auto b = p.numbers("bounds", Range{}, 2, 2);
    if (!(b[1] > b[0])) {
      p.fail("bounds", "must be [lower, upper] with lower < upper; got [" + std::to_string(b[0]) + ", " + std::to_string(b[1]) + "]");
    }
    ps.lower = b[0];
    ps.upper = b[1];
    ps.log_scale = p.boolean("log_scale", false);
    if (ps.log_scale && !(ps.lower > 0.0)) p.fail("bounds", "log_scale needs positive bounds");
    ps.linear = p.text("solve", {"search", "linear"}, "search") == "linear";
    for (const FieldReader& kr : p.objects("keys", "{experiment, key}", 1)) ps.keys.push_back(read_parameter_key(kr, spec, canonical, ps));
    if (ps.linear && !(ps.reference > 0.0)) {
      // The base config does not set a usable value: run at the geometric (or arithmetic) centre.
      ps.reference = ps.lower > 0.0 ? std::sqrt(ps.lower * ps.upper) : 0.5 * (ps.lower + ps.upper);
      if (ps.reference == 0.0) p.fail("bounds", "a linear parameter needs a non-zero reference value inside its bounds");
    }
    p.finish();
    spec.parameters.push_back(ps);
  }
}

// Held parameters: names unique among all parameters, keys that exist (checked like a searched
// parameter's, before the held values are applied), a reason.
void read_held_parameters(const FieldReader& root, JobSpec& spec, const std::map<std::string, json>& canonical) {
  if (!root.has("held_parameters")) return;
  std::set<std::string> names;
  for (const auto& p : spec.parameters) names.insert(p.name);
  for (const FieldReader& h : root.objects("held_parameters", "{name, unit, value, keys, why}")) {
    HeldParameterSpec hs;
    hs.name = h.text("name");
    if (!names.insert(hs.name).second) h.fail("name", "parameter '" + hs.name + "' is already a parameter of the job");
    hs.unit = h.text("unit");
    hs.value = h.number("value", Range{});
    hs.why = h.text("why");
    ParameterSpec unused;
    for (const FieldReader& kr : h.objects("keys", "{experiment, key}", 1)) {
      ParameterKey k = read_parameter_key(kr, spec, canonical, unused);
      for (const auto& p : spec.parameters) {
        for (const auto& pk : p.keys) {
          if (pk.experiment == k.experiment && pk.key == k.key) kr.fail("key", "'" + k.key + "' is set by the calibrated parameter '" + p.name + "'");
        }
      }
      hs.keys.push_back(k);
    }
    h.finish();
    spec.held.push_back(hs);
  }
}

TargetSpec read_target(const FieldReader& t, const JobSpec& spec) {
  TargetSpec ts;
  ts.experiment = t.text("experiment");
  if (!spec.experiments.count(ts.experiment)) {
    t.fail("experiment", "names no experiment of this job ('" + ts.experiment + "'); experiments are the keys of 'experiments'");
  }
  ts.field = t.text("field");
  if (ts.field.empty()) t.fail("field", "must be a dotted path into the result, e.g. 'angles_deg.h_over_r'");
  ts.value = t.number("value", Range{});
  ts.sigma = t.number("sigma", positive());
  ts.unit = t.text("unit");
  ts.noise_sd = t.number("noise_sd", at_least(0.0), 0.0);
  if (t.has("depends_linearly_on")) {
    ts.depends_linearly_on = t.text("depends_linearly_on");
    auto it = std::find_if(spec.parameters.begin(), spec.parameters.end(),
                           [&](const ParameterSpec& p) { return p.name == ts.depends_linearly_on; });
    if (it == spec.parameters.end() || !it->linear) {
      t.fail("depends_linearly_on", "must name a parameter with \"solve\": \"linear\"; got '" + ts.depends_linearly_on + "'");
    }
    bool sets = std::any_of(it->keys.begin(), it->keys.end(), [&](const ParameterKey& k) { return k.experiment == ts.experiment; });
    if (!sets) t.fail("depends_linearly_on", "parameter '" + ts.depends_linearly_on + "' sets no key of experiment '" + ts.experiment + "'");
  }
  t.finish();
  return ts;
}

// Targets: names unique, experiments of the job, a linear dependence only on a linear parameter
// that sets a key of the target's experiment.
void read_targets(const FieldReader& root, JobSpec& spec) {
  std::set<std::string> names;
  for (const FieldReader& t : root.objects("targets", "target objects", 1)) {
    const std::string name = t.text("name");
    if (!names.insert(name).second) t.fail("name", "target '" + name + "' is defined twice");
    TargetSpec ts = read_target(t, spec);
    ts.name = name;
    spec.targets.push_back(ts);
  }
}

// A linear parameter is solved from the targets that depend on it: it needs at least one.
void require_linear_targets(const JobSpec& spec) {
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    const auto& p = spec.parameters[i];
    if (!p.linear) continue;
    bool used = std::any_of(spec.targets.begin(), spec.targets.end(), [&](const TargetSpec& t) { return t.depends_linearly_on == p.name; });
    if (!used) throw ConfigError("parameters[" + std::to_string(i) + "].solve", "a linear parameter needs at least one target with depends_linearly_on = '" + p.name + "'");
  }
}

// The merged config's canonical run form (null when the engine does not know the experiment and
// the options allow that); a ConfigError is re-anchored at the job's field `prefix` (its inner
// "field '...': " prefix dropped).
json canonicalise(const json& merged, const std::string& prefix, const JobSpecOptions& options) {
  try {
    return canonical_run_form(merged);  // replicate configs too
  } catch (const ConfigError& e) {
    bool unknown = e.field() == "experiment";
    if (!unknown || options.require_known_experiments) {
      std::string msg = e.what();
      if (!e.field().empty() && msg.rfind("field '" + e.field() + "': ", 0) == 0) msg = msg.substr(e.field().size() + 10);
      throw ConfigError(prefix + (e.field().empty() ? "" : "." + e.field()), msg);
    }
  }
  return json();
}

// "cheap_fidelity": its experiments must be run ones (with targets), their cheap configs valid,
// and the job must take its noise floor from replicates or given noise (the two-fidelity loop runs
// no noise seeds).
void read_cheap_fidelity(const FieldReader& root, JobSpec& spec, const JobSpecOptions& options) {
  if (!root.has("cheap_fidelity")) return;
  FieldReader c = root.object("cheap_fidelity");
  CheapFidelitySpec& cheap = spec.cheap_fidelity;
  Range below_one = positive(1.0);
  below_one.max_open = true;  // (0, 1): a cheap fidelity costs something and less than the expensive one
  cheap.relative_cost = c.number("relative_cost", below_one);
  if (c.has("initial_points")) cheap.initial_points = static_cast<int>(c.integer("initial_points", 2, 10000));
  cheap.experiments = read_overrides(c, "experiments", spec);
  if (cheap.experiments.empty()) c.fail("experiments", "must name at least one experiment with its cheap-fidelity overrides");
  const std::vector<std::string> run = target_experiments(spec);
  for (const auto& [id, overrides] : cheap.experiments) {
    if (std::find(run.begin(), run.end(), id) == run.end()) {
      c.fail("experiments." + id, "experiment '" + id + "' has no target, so it is not run at either fidelity");
    }
    canonicalise(merged_config(spec, id, true), "cheap_fidelity.experiments." + id, options);  // validates
  }
  if (spec.noise_seeds > 0) {
    root.fail("noise_seeds", "must be 0 with a cheap_fidelity: the two-fidelity loop takes its noise floor from the experiments' replicates");
  }
  c.finish();
}

// Budget, seeds and batch size; with noise seeds, the seed key must exist in every run experiment.
void read_run_settings(const FieldReader& root, JobSpec& spec, const std::map<std::string, json>& canonical) {
  spec.budget = static_cast<int>(root.integer("budget", 1, 100000, 30));
  spec.seed = static_cast<unsigned long>(root.integer("seed", 0, 2147483647, 1));
  spec.noise_seeds = static_cast<int>(root.integer("noise_seeds", 0, 100, 0));
  if (root.has("noise_seed_key")) spec.noise_seed_key = root.text("noise_seed_key");
  if (root.has("batch_size")) spec.batch_size = static_cast<int>(root.integer("batch_size", 1, 256));
  spec.probe_undetermined = root.boolean("probe_undetermined", true);
  if (spec.noise_seeds == 0) return;
  for (const auto& id : target_experiments(spec)) {
    const json merged = merged_config(spec, id);
    if (!find_job_key(merged, canonical, id, spec.noise_seed_key)) {
      root.fail("noise_seed_key", "'" + spec.noise_seed_key + "' does not exist in the config of experiment '" + id + "', so other seeds cannot be run");
    }
  }
}

}  // namespace

const json* find_result_field(const json& result, const std::string& dotted) {
  auto parts = split_dotted_key(dotted);
  const json* node = &result;
  for (const auto& p : parts) {
    if (!node->is_object()) return nullptr;
    auto it = node->find(p);
    if (it == node->end()) return nullptr;
    node = &*it;
  }
  return node;
}

std::vector<std::string> numeric_result_fields(const json& result) {
  std::vector<std::string> out;
  std::function<void(const json&, const std::string&)> walk = [&](const json& j, const std::string& prefix) {
    if (j.is_object()) {
      for (auto it = j.begin(); it != j.end(); ++it) walk(it.value(), prefix.empty() ? it.key() : prefix + "." + it.key());
    } else if (j.is_number() && !prefix.empty()) {
      out.push_back(prefix);
    }
  };
  walk(result, "");
  return out;
}

JobSpec parse_job_spec(const json& spec_json, const std::string& base_dir, const JobSpecOptions& options) {
  FieldReader root(spec_json, "", nullptr);
  JobSpec spec;
  spec.name = root.text("name");
  spec.simulant = root.text("simulant");

  read_experiments(root, base_dir, spec);
  spec.fixed = read_overrides(root, "fixed", spec);
  spec.fidelity = read_overrides(root, "fidelity", spec);

  // Canonical forms of the merged configs, when the engine knows the experiment.
  std::map<std::string, json> canonical;
  for (const auto& [id, base] : spec.experiments) {
    if (json c = canonicalise(merged_config(spec, id), "experiments." + id, options); !c.is_null()) canonical[id] = std::move(c);
  }

  read_parameters(root, spec, canonical);
  read_held_parameters(root, spec, canonical);
  read_targets(root, spec);
  require_linear_targets(spec);
  read_run_settings(root, spec, canonical);
  read_cheap_fidelity(root, spec, options);
  root.finish();
  return spec;
}

JobSpec load_job_spec(const std::string& path, const JobSpecOptions& options) {
  json j = load_json_file(path);
  return parse_job_spec(j, std::filesystem::path(path).parent_path().string(), options);
}

json experiment_config(const JobSpec& spec, const std::string& experiment, const std::vector<double>& values, bool cheap) {
  json c = merged_config(spec, experiment, cheap);
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    for (const auto& k : spec.parameters[i].keys) {
      if (k.experiment == experiment) apply_override(c, k.key, values.at(i));
    }
  }
  return c;
}

std::vector<std::string> target_experiments(const JobSpec& spec) {
  std::vector<std::string> out;
  for (const auto& t : spec.targets) {
    if (std::find(out.begin(), out.end(), t.experiment) == out.end()) out.push_back(t.experiment);
  }
  return out;
}

std::vector<int> searched_parameters(const JobSpec& spec) {
  std::vector<int> out;
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    if (!spec.parameters[i].linear) out.push_back(static_cast<int>(i));
  }
  return out;
}

}  // namespace regocal
