#include "service/common/simulant_job.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "optimizer/job_spec.hpp"
#include "service/http/experiment_library.hpp"

namespace regocal {

namespace {

// A measurement turned into a target of the job.
struct PlannedTarget {
  const SheetMeasurement* m;
  std::string experiment, field;
  double sigma;
};

std::string field_of(const json& recipe, const SheetMeasurement& m) {
  std::string f = recipe["tests"][m.test]["operators"][m.op]["field"].get<std::string>();
  auto put = [&f](const std::string& slot, const std::string& value) {
    if (auto at = f.find(slot); at != std::string::npos) f.replace(at, slot.size(), value);
  };
  put("{run}", m.run);
  put("{runs}", m.run_from + "_" + m.run_to);
  return f;
}

std::string experiment_of(const json& recipe, const std::string& test) { return recipe["tests"][test]["experiment"].get<std::string>(); }

// sigma of a target: the spread of one reading, or (diagnosis) of the mean of the replicates.
double sigma_of(const SheetMeasurement& m, const std::string& rule) {
  return rule == "sd_of_mean" && m.replicates > 1 ? m.sd / std::sqrt(double(m.replicates)) : m.sd;
}

json sigma_note(const SheetMeasurement& m, const std::string& rule) {
  if (m.sigma_from == "replicates") {
    return rule == "sd_of_mean" ? "sd of the " + std::to_string(m.replicates) + " readings / sqrt(" + std::to_string(m.replicates) + ")"
                                : "sd of the " + std::to_string(m.replicates) + " readings";
  }
  return m.sigma_from == "range" ? "half the range" : "the sheet's sigma";
}

// The sheet's material data, conditions and (pin) lab record for one experiment of the job.
json fixed_for(const SimulantSheet& s, const json& recipe, const std::string& test) {
  const json& rule = recipe["tests"][test];
  json fixed = json::object();
  for (auto it = rule["material_keys"].begin(); it != rule["material_keys"].end(); ++it) {
    if (auto v = s.material.find(it.key()); v != s.material.end()) fixed[it.value().get<std::string>()] = v->second;
  }
  const std::string density = test == "pin_on_disc" ? "bulk_density_kg_m3" : "dem_true_density_kg_m3";
  if (!s.material.count(density)) {
    throw ConfigError(density, "is needed by the " + test + " test (the density of its grains: " +
                                   rule["material_keys"][density].get<std::string>() + "); the sheet gives none (null or absent)");
  }
  const SheetTest& t = s.tests.at(test);
  for (auto it = t.conditions.begin(); it != t.conditions.end(); ++it) {
    const json& c = rule["conditions"][it.key()];
    if (c.contains("key")) fixed[c["key"].get<std::string>()] = it.value();
  }
  if (rule.contains("runs")) {
    json distances = json::array(), measured = json::object();
    for (const auto& label : rule["runs"]) {
      distances.push_back(t.run_distances_m.at(label.get<std::string>()));
      measured[label.get<std::string>()] = nullptr;
    }
    for (const auto& m : s.measurements) {
      if (m.test == test && m.op == "mass_change") measured[m.run] = m.value;
    }
    fixed["lab.simulant"] = s.name;
    fixed["lab.source"] = t.source.empty() ? s.source_document : t.source;
    fixed["lab.run_distances_m"] = distances;
    fixed["lab.measured_mass_change_g"] = measured;
  }
  return fixed;
}

// The calibration's targets: the read-outs the recipe marks "target", and one wear target (the
// mass change between runs when given, else the longest run's mass change). The rest are left out
// with the recipe's reason.
std::vector<PlannedTarget> calibration_targets(const SimulantSheet& s, const json& recipe, json& left_out) {
  const json& roles = recipe["calibration"]["targets"];
  const std::string rule = recipe["calibration"]["sigma_from_replicates"];
  const bool have_between = std::any_of(s.measurements.begin(), s.measurements.end(), [](const SheetMeasurement& m) { return m.op == "mass_change_between_runs"; });
  const SheetMeasurement* longest = nullptr;
  for (const auto& m : s.measurements) {
    if (m.op != "mass_change") continue;
    const auto& d = s.tests.at(m.test).run_distances_m;
    if (!longest || d.at(m.run) > d.at(longest->run)) longest = &m;
  }
  std::vector<PlannedTarget> out;
  for (const auto& m : s.measurements) {
    const json& role = roles.at(m.op);
    const bool used = role == "target" || (m.op == "mass_change" && !have_between && &m == longest);
    if (used) {
      out.push_back({&m, experiment_of(recipe, m.test), field_of(recipe, m), sigma_of(m, rule)});
    } else {
      left_out.push_back({{"measurement", m.name}, {"operator", m.op}, {"why", role.is_string() ? role.get<std::string>() : "not a calibration target"}});
    }
  }
  return out;
}

// The config value a held parameter keeps: the shipped experiment config's, after the job's fixed.
double held_value(const json& job, const std::string& experiment, const std::string& key) {
  json one = {{"experiments", {{experiment, job["experiments"][experiment]}}}};
  json config = http::resolve_config_refs(one)["experiments"][experiment];
  if (job["fixed"].contains(experiment)) {
    for (auto it = job["fixed"][experiment].begin(); it != job["fixed"][experiment].end(); ++it) apply_override(config, it.key(), it.value());
  }
  const json* v = find_result_field(config, key);  // the job spec's dotted lookup
  if (!v || !v->is_number()) throw ConfigError("", "recipe key '" + key + "' is not a number in the shipped '" + experiment + "' config");
  return v->get<double>();
}

// Which recipe parameters the targets determine. Each target pays for one searched parameter it is
// determined by, the parameters taken in priority order (friction and cohesion share the heap
// angles: one angle buys one of them); a closed-form parameter needs one target of its own kind.
std::vector<bool> determined(const json& parameters, const std::vector<PlannedTarget>& targets) {
  std::vector<size_t> order(parameters.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return parameters[a].value("priority", 99) < parameters[b].value("priority", 99); });
  std::vector<bool> used(targets.size(), false), out(parameters.size(), false);
  for (size_t i : order) {
    const json& by = parameters[i]["determined_by"];
    const bool linear = parameters[i].value("solve", "search") == "linear";
    for (size_t t = 0; t < targets.size() && !out[i]; ++t) {
      if ((linear || !used[t]) && std::find(by.begin(), by.end(), targets[t].m->op) != by.end()) {
        out[i] = true;
        if (!linear) used[t] = true;
      }
    }
  }
  return out;
}

// The job's parameters in recipe order: searched (or solved linearly) when determined, held at
// their config value otherwise; a parameter without a key in the job's experiments is left out.
void plan_parameters(json& job, const json& parameters, const std::string& fidelity, const std::vector<PlannedTarget>& targets,
                     json& plan) {
  job["parameters"] = json::array();
  json held = json::array(), absent = json::array();
  const std::vector<bool> is_determined = determined(parameters, targets);
  for (size_t i = 0; i < parameters.size(); ++i) {
    const json& p = parameters[i];
    const std::string name = p["name"];
    json keys = json::array();
    // One dotted key per experiment, or a list of them (rolling friction acts at every grain contact).
    for (auto it = p["keys"].begin(); it != p["keys"].end(); ++it) {
      if (!job["experiments"].contains(it.key())) continue;
      for (const auto& key : it.value().is_array() ? it.value() : json::array({it.value()})) keys.push_back({{"experiment", it.key()}, {"key", key}});
    }
    if (keys.empty()) {
      absent.push_back({{"name", name}, {"why", "none of the experiments it acts in is run: no measurement on the sheet needs them"}});
      continue;
    }
    if (!is_determined[i]) {
      std::string from = keys[0]["experiment"], key = keys[0]["key"];
      for (const auto& k : keys) {
        if (k["experiment"] == p.value("held_from", "")) from = k["experiment"], key = k["key"];
      }
      held.push_back({{"name", name}, {"unit", p["unit"]}, {"value", held_value(job, from, key)}, {"keys", keys}, {"why", p["held_why"]}});
      continue;
    }
    json q = {{"name", name}, {"unit", p["unit"]}, {"keys", keys}};
    q["bounds"] = p["bounds"].is_object() ? p["bounds"].at(fidelity) : p["bounds"];
    if (p.value("log_scale", false)) q["log_scale"] = true;
    if (p.contains("solve")) q["solve"] = p["solve"];
    job["parameters"].push_back(q);
  }
  if (!held.empty()) job["held_parameters"] = held;
  plan["parameters_not_in_job"] = absent;
}

json target_json(const PlannedTarget& t, const json& job) {
  json j = {{"name", t.m->name}, {"experiment", t.experiment}, {"field", t.field}, {"value", t.m->value}, {"sigma", t.sigma}, {"unit", t.m->unit}};
  // A target read linearly in a closed-form parameter (the wear coefficient) says so.
  for (const auto& p : job["parameters"]) {
    if (p.value("solve", "search") == "linear" && (t.m->op == "mass_change" || t.m->op == "mass_change_between_runs")) j["depends_linearly_on"] = p["name"];
  }
  return j;
}

json experiments_and_fixed(json& job, const SimulantSheet& s, const json& recipe, const std::vector<PlannedTarget>& targets,
                           const json& refs) {
  job["experiments"] = json::object();
  job["fixed"] = json::object();
  json tests = json::object();
  for (const auto& t : targets) {
    if (job["experiments"].contains(t.experiment)) continue;
    job["experiments"][t.experiment] = {{"config_ref", refs.at(t.experiment)}};
    job["fixed"][t.experiment] = fixed_for(s, recipe, t.m->test);
    tests[t.experiment] = t.m->test;
  }
  return tests;
}

json measurement_plan(const std::vector<PlannedTarget>& targets, const std::string& rule) {
  json out = json::array();
  for (const auto& t : targets) {
    out.push_back({{"measurement", t.m->name}, {"operator", t.m->op}, {"field", t.field}, {"sigma", t.sigma},
                   {"sigma_from", sigma_note(*t.m, rule)}, {"source", t.m->source}});
  }
  return out;
}

// The diagnosis's targets: every measurement the recipe's diagnosis reads, with its diagnosis
// field (the base model reads every angle as h/r, every friction as the steady one) and its
// target info (group, replicates, covariates, lab operator).
std::vector<PlannedTarget> diagnosis_targets(const SimulantSheet& s, const json& recipe, json& info, json& left_out) {
  const json& d = recipe["diagnosis"];
  std::vector<PlannedTarget> out;
  for (const auto& m : s.measurements) {
    const json& role = d["targets"].at(m.op);
    if (role.is_string()) {
      left_out.push_back({{"measurement", m.name}, {"operator", m.op}, {"why", role}});
      continue;
    }
    const std::string field = d["fields"].contains(m.op) ? d["fields"][m.op].get<std::string>() : field_of(recipe, m);
    out.push_back({&m, experiment_of(recipe, m.test), field, sigma_of(m, d["sigma_from_replicates"])});
    json t = {{"group", role["group"]}};
    if (m.replicates > 1) t["replicates"] = m.replicates;
    if (role.contains("covariates")) t["covariates"] = role["covariates"];
    if (role.contains("covariate_from_run")) t["covariates"] = {{role["covariate_from_run"].get<std::string>(), s.tests.at(m.test).run_distances_m.at(m.run)}};
    if (role.contains("lab_operator")) t["lab_operator"] = role["lab_operator"];
    info[m.name] = t;
  }
  return out;
}

// The recipe's hold-out (early wear predicted from late) when the sheet has every run it needs.
json diagnosis_holdouts(const json& rule, const std::vector<PlannedTarget>& targets) {
  std::map<std::string, std::string> mass_target;  // run -> target name
  for (const auto& t : targets) {
    if (t.m->op == "mass_change") mass_target[t.m->run] = t.m->name;
  }
  for (const auto& run : rule["needs_runs"]) {
    if (!mass_target.count(run.get<std::string>())) return json::array();
  }
  json fit = json::array(), predict = json::array();
  std::set<std::string> predicted;
  for (const auto& run : rule["predict_runs"]) predicted.insert(mass_target.at(run.get<std::string>()));
  for (const auto& t : targets) (predicted.count(t.m->name) ? predict : fit).push_back(t.m->name);
  return json::array({{{"name", rule["name"]}, {"fit", fit}, {"predict", predict}}});
}

}  // namespace

std::vector<std::string> sheet_fidelities(const json& recipe) {
  std::vector<std::string> out;
  for (auto it = recipe["calibration"]["fidelities"].begin(); it != recipe["calibration"]["fidelities"].end(); ++it) out.push_back(it.key());
  return out;
}

namespace {

// The recipe's per-experiment overrides of the experiments the job runs, as its "fidelity".
void add_fidelity(json& job, const json& overrides) {
  json block = json::object();
  for (auto it = job["experiments"].begin(); it != job["experiments"].end(); ++it) {
    if (overrides.contains(it.key())) block[it.key()] = overrides[it.key()];
  }
  if (!block.empty()) job["fidelity"] = block;
}

}  // namespace

json calibration_job_from_sheet(const SimulantSheet& s, const std::string& fidelity, const json& recipe) {
  const json& cal = recipe["calibration"];
  if (!cal["fidelities"].contains(fidelity)) {
    std::string known;
    for (const auto& f : sheet_fidelities(recipe)) known += (known.empty() ? "" : ", ") + f;
    throw ConfigError("fidelity", "'" + fidelity + "' is not a fidelity of the recipe; known: " + known);
  }
  const json& fid = cal["fidelities"][fidelity];
  json plan = {{"sheet", s.name}, {"fidelity", fidelity}, {"recipe", "configs/simulant_jobs.json"}};
  json left_out = json::array();
  const std::vector<PlannedTarget> targets = calibration_targets(s, recipe, left_out);
  if (targets.empty()) throw ConfigError("measurements", "none of the sheet's measurements is a calibration read-out (h_over_r, bottom_slope, cof_steady, a pin mass change)");

  json job = {{"name", s.name + " calibration from its simulant sheet (" + fidelity + ")"}, {"simulant", s.name}};
  const json tests = experiments_and_fixed(job, s, recipe, targets, fid["experiments"]);
  plan_parameters(job, cal["parameters"], fidelity, targets, plan);
  job["targets"] = json::array();
  for (const auto& t : targets) job["targets"].push_back(target_json(t, job));
  add_fidelity(job, fid["fidelity"]);
  int searched = 0;
  for (const auto& p : job["parameters"]) searched += p.value("solve", "search") == "search" ? 1 : 0;
  job["budget"] = fid["budget_per_searched_parameter"].get<int>() * std::max(1, searched);
  job["seed"] = cal["seed"];
  if (fid["noise_seeds"].get<int>() > 0) job["noise_seeds"] = fid["noise_seeds"];
  plan["tests"] = tests;
  plan["targets"] = measurement_plan(targets, cal["sigma_from_replicates"]);
  plan["measurements_left_out"] = left_out;
  job["_built_from_sheet"] = plan;
  return job;
}

json diagnosis_spec_from_sheet(const SimulantSheet& s, const json& recipe) {
  const json& d = recipe["diagnosis"];
  json plan = {{"sheet", s.name}, {"recipe", "configs/simulant_jobs.json"}};
  json info = json::object(), left_out = json::array();
  const std::vector<PlannedTarget> targets = diagnosis_targets(s, recipe, info, left_out);
  if (targets.empty()) throw ConfigError("measurements", "none of the sheet's measurements is a diagnosis read-out");

  json job = {{"name", s.name + " base model from its simulant sheet"}, {"simulant", s.name}};
  const json tests = experiments_and_fixed(job, s, recipe, targets, d["experiments"]);
  plan_parameters(job, d["parameters"], "", targets, plan);
  job["targets"] = json::array();
  for (const auto& t : targets) job["targets"].push_back(target_json(t, job));
  for (const char* k : {"budget", "seed", "batch_size"}) job[k] = d[k];
  if (d.contains("fidelity")) add_fidelity(job, d["fidelity"]);

  json spec = {{"name", s.name + " model gap from its simulant sheet"}, {"simulant", s.name}, {"job", job},
               {"regolith_material", recipe["regolith_material"]}, {"targets", info}};
  json probes = json::array();
  for (const auto& p : d["probes"]) {
    if (!job["experiments"].contains(p["experiment"].get<std::string>())) continue;
    // A probe watches a field no target reads; a sheet that measures it has made it a target.
    const bool measured = std::any_of(targets.begin(), targets.end(), [&](const PlannedTarget& t) { return t.field == p["field"]; });
    if (measured) continue;
    json q = p;
    q.erase("test");
    probes.push_back(q);
  }
  if (!probes.empty()) spec["probes"] = probes;
  if (json h = diagnosis_holdouts(d["holdout"], targets); !h.empty()) spec["holdouts"] = h;
  for (const char* k : {"seeds", "max_effects", "max_refits", "refit_budget", "refits", "effects"}) spec[k] = d[k];
  plan["tests"] = tests;
  plan["targets"] = measurement_plan(targets, d["sigma_from_replicates"]);
  plan["measurements_left_out"] = left_out;
  plan["fields_why"] = d["fields_why"];
  spec["_built_from_sheet"] = plan;
  return spec;
}

}  // namespace regocal
