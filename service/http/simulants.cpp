#include "service/http/simulants.hpp"

#include "service/common/simulant_job.hpp"
#include "service/http/errors.hpp"

namespace regocal::http {

namespace {

// A sheet's measurements as rows of the measurement store (queried with the other datasets).
std::vector<Measurement> sheet_rows(const SimulantSheet& s) {
  std::vector<Measurement> out;
  for (const auto& m : s.measurements) {
    Measurement x;
    x.dataset = "sheet:" + s.name;
    x.simulant = s.name;
    x.observable = m.test + "." + m.op;
    x.conditions = s.tests.at(m.test).conditions;
    if (!m.run.empty()) x.conditions["run"] = m.run;
    if (!m.run_from.empty()) x.conditions["runs"] = {m.run_from, m.run_to};
    x.value = m.value;
    x.uncertainty = m.sd;
    x.unit = m.unit;
    x.source = m.source;
    out.push_back(std::move(x));
  }
  return out;
}

SimulantRecord read_sheet_body(const FieldReader& root) {
  const json& sheet = root.raw("sheet");
  root.finish();
  SimulantSheet parsed;
  try {
    parsed = parse_simulant_sheet(sheet);
  } catch (const ConfigError& e) {
    const std::string field = e.field().empty() ? "sheet" : "sheet." + e.field();
    std::string message = e.what();
    if (auto at = message.find("': "); !e.field().empty() && at != std::string::npos) message = message.substr(at + 3);
    throw ConfigError(field, message);
  }
  return {parsed.name, {{"sheet", sheet}}, parsed.source_document, sheet_rows(parsed)};
}

Measurement read_measurement_row(const FieldReader& m, const std::string& simulant) {
  Measurement x;
  x.dataset = m.text("dataset");
  x.simulant = simulant;
  x.observable = m.text("observable");
  if (m.has("conditions")) {
    x.conditions = m.raw("conditions");
    if (!x.conditions.is_object()) m.fail("conditions", "must be an object, e.g. {\"normal_stress_Pa\": 5000}");
  }
  x.value = m.number("value", Range{});
  if (m.has("uncertainty")) x.uncertainty = m.number("uncertainty", at_least(0.0));
  x.unit = m.text("unit");
  x.source = m.has("source") ? m.text("source") : "";
  m.finish();
  return x;
}

}  // namespace

SimulantRecord read_simulant_body(const json& body) {
  if (!body.is_object()) throw ConfigError("", "the body must be a JSON object");
  FieldReader root(body, "", nullptr);
  if (root.has("sheet")) {
    for (const char* other : {"name", "data", "source", "measurements"}) {
      if (root.has(other)) root.fail(other, "goes in the sheet: give either {\"sheet\": ...} or name, data, source, measurements");
    }
    return read_sheet_body(root);
  }
  SimulantRecord r;
  r.name = root.text("name");
  r.data = root.raw("data");
  if (!r.data.is_object()) root.fail("data", "must be an object of material data with SI units in the field names (density_kg_m3, ...)");
  if (r.data.contains("sheet")) root.fail("data.sheet", "a sheet is posted as {\"sheet\": ...}, where it is checked");
  r.source = root.has("source") ? root.text("source") : "";
  if (root.has("measurements")) {
    for (const FieldReader& m : root.objects("measurements", "measurement objects")) r.measurements.push_back(read_measurement_row(m, r.name));
  }
  root.finish();
  return r;
}

json stored_sheet(const Simulant& s) {
  if (!s.data.is_object() || !s.data.contains("sheet")) {
    throw HttpError(409, "name", "simulant '" + s.name + "' was stored without a simulant sheet, so there is nothing to build a job from; "
                                 "store one with POST /v1/simulants {\"sheet\": ...} (docs/new_simulant.md)");
  }
  return s.data["sheet"];
}

json calibration_job_for_simulant(const Simulant& s, const json& body) {
  if (!body.is_object()) throw ConfigError("", "the body must be a JSON object: {\"fidelity\": \"quick\", \"budget\": 30}, both optional");
  FieldReader root(body, "", nullptr);
  const std::vector<std::string> fidelities = sheet_fidelities();
  const std::string fidelity = root.text("fidelity", fidelities, "quick");
  const long budget = root.integer("budget", 1, 100000, 0);
  root.finish();
  const json sheet = stored_sheet(s);
  json job = calibration_job_from_sheet(parse_simulant_sheet(sheet), fidelity);
  if (budget > 0) job["budget"] = budget;
  return job;
}

}  // namespace regocal::http
