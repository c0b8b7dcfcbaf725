#include "service/common/simulant_sheet.hpp"

#include <cmath>
#include <regex>
#include <set>

namespace regocal {

const std::map<std::string, std::string>& simulant_recipe_files();  // generated (simulant_recipe.cpp.in)

const json& simulant_recipe() {
  static const json recipe = json::parse(simulant_recipe_files().at("simulant_jobs.json"));
  return recipe;
}

namespace {

// Material data a sheet may give, each with a `<stem>_source` beside it; null = not known.
struct MaterialField {
  const char* field;
  const char* source;
  Range range;
};

const std::vector<MaterialField>& material_fields() {
  static const std::vector<MaterialField> fields = {
      {"bulk_density_kg_m3", "bulk_density_source", positive(30000.0)},
      {"particle_density_kg_m3", "particle_density_source", positive(30000.0)},
      {"dem_true_density_kg_m3", "dem_true_density_source", positive(30000.0)},
      {"youngs_modulus_Pa", "youngs_modulus_source", positive(1e13)},
      {"dem_youngs_modulus_Pa", "dem_youngs_modulus_source", positive(1e13)},
      {"poisson_ratio", "poisson_ratio_source", Range{0.0, 0.5, false, true}},
      {"grain_size_m", "grain_size_source", positive(1.0)},
  };
  return fields;
}

std::string joined(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

std::vector<std::string> keys_of(const json& object) {
  std::vector<std::string> out;
  for (auto it = object.begin(); it != object.end(); ++it) {
    if (it.key().empty() || it.key()[0] != '_') out.push_back(it.key());
  }
  return out;
}

void read_material(const FieldReader& root, SimulantSheet& s) {
  for (const MaterialField& m : material_fields()) {
    if (root.has(m.source)) root.text(m.source);
    if (!root.has(m.field)) continue;
    if (root.raw(m.field).is_null()) continue;  // not known
    s.material[m.field] = root.number(m.field, m.range);
  }
}

// One condition of a test: a number set on the experiment's config, or a name from a fixed list.
void read_condition(const FieldReader& c, const std::string& name, const json& rule, SheetTest& t) {
  if (rule.contains("allowed")) {
    std::vector<std::string> allowed = rule["allowed"].get<std::vector<std::string>>();
    const std::string v = c.text(name);
    if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
      c.fail(name, "'" + v + "' cannot be reproduced: allowed " + joined(allowed) + " (" + rule["why"].get<std::string>() + ")");
    }
    t.conditions[name] = v;
  } else {
    t.conditions[name] = c.number(name, positive());
  }
}

SheetTest read_test(const FieldReader& r, const std::string& id, const json& rule) {
  SheetTest t;
  if (r.has("conditions")) {
    FieldReader c = r.object("conditions");
    const json& known = rule["conditions"];
    for (const auto& name : c.keys()) {
      if (!known.contains(name)) c.fail(name, "is not a condition the engine's " + id + " test takes; known: " + joined(keys_of(known)));
      read_condition(c, name, known[name], t);
    }
    c.finish();
  }
  if (rule.contains("runs")) {
    const std::vector<std::string> labels = rule["runs"].get<std::vector<std::string>>();
    FieldReader runs = r.object("run_distances_m");
    for (const auto& label : runs.keys()) {
      if (std::find(labels.begin(), labels.end(), label) == labels.end()) {
        runs.fail(label, "is not a run the engine's read-out has: it predicts runs " + joined(labels) + " (at any sliding distances)");
      }
    }
    for (const auto& label : labels) t.run_distances_m[label] = runs.number(label, positive(1e6));
    t.runs = labels;
    runs.finish();
  }
  t.source = r.has("source") ? r.text("source") : "";
  r.finish();
  return t;
}

void read_tests(const FieldReader& root, const json& recipe, SimulantSheet& s) {
  FieldReader tests = root.object("tests");
  const json& known = recipe["tests"];
  for (const auto& id : tests.keys()) {
    if (!known.contains(id)) tests.fail(id, "is not a lab test the engine reproduces; known: " + joined(keys_of(known)));
    s.tests[id] = read_test(tests.object(id), id, known[id]);
  }
  tests.finish();
}

// The value and spread of a measurement: exactly one of value + sigma, replicates, range.
void read_spread(const FieldReader& m, SheetMeasurement& x) {
  const int forms = int(m.has("value")) + int(m.has("replicates")) + int(m.has("range"));
  if (forms != 1) m.fail("value", "give exactly one of 'value' with 'sigma', 'replicates' (the readings) or 'range' ([low, high])");
  if (m.has("value")) {
    x.value = m.number("value", Range{});
    if (!m.has("sigma")) m.fail("sigma", "is required with a single value (its one-reading uncertainty, in the measurement's unit)");
    x.sd = m.number("sigma", positive());
    x.sigma_from = "given";
  } else if (m.has("replicates")) {
    const std::vector<double> v = m.numbers("replicates", Range{}, 2, 100000);
    double mean = 0.0, ss = 0.0;
    for (double r : v) mean += r / double(v.size());
    for (double r : v) ss += (r - mean) * (r - mean);
    x.value = mean;
    x.sd = std::sqrt(ss / double(v.size() - 1));
    x.replicates = static_cast<int>(v.size());
    x.sigma_from = "replicates";
    if (!(x.sd > 0.0)) m.fail("replicates", "are all equal: their spread is zero; give 'value' and 'sigma' instead");
  } else {
    const std::vector<double> b = m.numbers("range", Range{}, 2, 2);
    if (!(b[1] > b[0])) m.fail("range", "must be [low, high] with low < high");
    x.value = 0.5 * (b[0] + b[1]);
    x.sd = 0.5 * (b[1] - b[0]);
    x.sigma_from = "range";
  }
  if (m.has("sigma_source")) m.text("sigma_source");
}

// The run(s) a pin mass measurement refers to, checked against the test's runs.
void read_runs(const FieldReader& m, const SheetTest& test, SheetMeasurement& x) {
  auto known = [&](const std::string& field, const std::string& run) {
    if (!test.run_distances_m.count(run)) m.fail(field, "'" + run + "' is not a run of the test; its runs: " + joined(test.runs));
  };
  if (x.op == "mass_change") {
    x.run = m.text("run");
    known("run", x.run);
  } else if (x.op == "mass_change_between_runs") {
    const json& r = m.raw("runs");
    if (!r.is_array() || r.size() != 2 || !r[0].is_string() || !r[1].is_string()) m.fail("runs", "must be two run labels, e.g. [\"R15\", \"R30\"]");
    x.run_from = r[0].get<std::string>();
    x.run_to = r[1].get<std::string>();
    known("runs", x.run_from);
    known("runs", x.run_to);
  }
}

SheetMeasurement read_measurement(const FieldReader& m, const json& recipe, const SimulantSheet& s) {
  SheetMeasurement x;
  x.name = m.text("name");
  x.test = m.text("test");
  const json& tests = recipe["tests"];
  if (!tests.contains(x.test)) m.fail("test", "'" + x.test + "' is not a lab test the engine reproduces; known: " + joined(keys_of(tests)));
  if (!s.tests.count(x.test)) m.fail("test", "'" + x.test + "' has no entry under 'tests' (its conditions and source)");
  const json& ops = tests[x.test]["operators"];
  x.op = m.text("operator");
  if (!ops.contains(x.op)) m.fail("operator", "'" + x.op + "' is not a read-out the engine's " + x.test + " test has; known: " + joined(keys_of(ops)));
  x.unit = m.text("unit");
  const std::string unit = ops[x.op]["unit"].get<std::string>();
  if (x.unit != unit) m.fail("unit", "'" + x.unit + "': " + x.op + " is read in " + unit);
  read_spread(m, x);
  read_runs(m, s.tests.at(x.test), x);
  if (x.op == "mass_change_between_runs") {
    const auto& order = s.tests.at(x.test).runs;
    const auto at = [&](const std::string& r) { return std::find(order.begin(), order.end(), r) - order.begin(); };
    if (at(x.run_to) != at(x.run_from) + 1) m.fail("runs", "must be two consecutive runs (the read-out gives R2_R6, R6_R15, R15_R30)");
  }
  x.source = m.text("source");
  if (m.has("note")) m.text("note");
  m.finish();
  return x;
}

}  // namespace

SimulantSheet parse_simulant_sheet(const json& sheet, const json& recipe) {
  if (!sheet.is_object()) throw ConfigError("", "a simulant sheet is a JSON object (docs/new_simulant.md)");
  FieldReader root(sheet, "", nullptr);
  const std::string format = root.text("sheet_format");
  if (format != kSimulantSheetFormat) root.fail("sheet_format", "'" + format + "' is not a known sheet format; this build reads '" + std::string(kSimulantSheetFormat) + "'");
  SimulantSheet s;
  s.name = root.text("name");
  if (!std::regex_match(s.name, std::regex("[A-Za-z0-9][A-Za-z0-9._-]{0,63}"))) {
    root.fail("name", "'" + s.name + "' must be 1-64 letters, digits, '.', '_' or '-', starting with a letter or digit (it names the simulant in URLs)");
  }
  for (const char* text : {"description", "source_document", "shape_class", "shape_class_source"}) {
    if (root.has(text)) root.text(text);
  }
  s.source_document = root.has("source_document") ? root.text("source_document") : "";
  for (const char* free_form : {"composition_wt_pct", "observations"}) {
    if (root.has(free_form) && !root.raw(free_form).is_object()) root.fail(free_form, "must be an object");
  }
  read_material(root, s);
  read_tests(root, recipe, s);
  std::set<std::string> names;
  for (const FieldReader& m : root.objects("measurements", "{name, test, operator, unit, value+sigma | replicates | range, source}", 1)) {
    SheetMeasurement x = read_measurement(m, recipe, s);
    if (!names.insert(x.name).second) m.fail("name", "'" + x.name + "' names two measurements");
    s.measurements.push_back(std::move(x));
  }
  root.finish();
  return s;
}

}  // namespace regocal
