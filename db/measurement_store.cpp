#include "db/measurement_store.hpp"

#include <cmath>

namespace regocal {

namespace {

constexpr const char* kColumns =
    "id, dataset, simulant, observable, conditions, value, uncertainty, unit, source FROM measurements";

Measurement read_measurement(const Statement& s) {
  Measurement m;
  m.id = s.int64(0);
  m.dataset = s.text(1);
  m.simulant = s.optional_text(2);
  m.observable = s.text(3);
  m.conditions = json::parse(s.text(4));
  m.value = s.real(5);
  m.uncertainty = s.optional_real(6);
  m.unit = s.text(7);
  m.source = s.text(8);
  return m;
}

void validate(const Measurement& m) {
  if (m.dataset.empty()) throw ConfigError("dataset", "is required (a non-empty string)");
  if (m.observable.empty()) throw ConfigError("observable", "is required (a non-empty string)");
  if (m.unit.empty()) throw ConfigError("unit", "is required (e.g. \"deg\", \"Pa\", \"kg_m3\"; \"1\" if dimensionless)");
  if (!m.conditions.is_object()) throw ConfigError("conditions", "must be a JSON object");
  if (!std::isfinite(m.value)) throw ConfigError("value", "must be a finite number");
  if (m.uncertainty && !(std::isfinite(*m.uncertainty) && *m.uncertainty >= 0)) {
    throw ConfigError("uncertainty", "must be a finite number >= 0 (in the measurement's unit)");
  }
}

}  // namespace

json Measurement::to_json() const {
  return {{"id", id},
          {"dataset", dataset},
          {"simulant", simulant ? json(*simulant) : json(nullptr)},
          {"observable", observable},
          {"conditions", conditions},
          {"value", value},
          {"uncertainty", uncertainty ? json(*uncertainty) : json(nullptr)},
          {"unit", unit},
          {"source", source}};
}

std::int64_t MeasurementStore::add(const Measurement& m) {
  validate(m);
  return db_.transaction([&] {
    if (m.simulant) {
      // Checked here for a clear message; the foreign key enforces it regardless.
      Statement known(db_, "SELECT 1 FROM simulants WHERE name = ?");
      known.bind(1, *m.simulant);
      if (!known.step()) throw ConfigError("simulant", "unknown simulant '" + *m.simulant + "'; add it to the simulants first");
    }
    Statement s(db_,
                "INSERT INTO measurements (dataset, simulant, observable, conditions, value, uncertainty, unit, "
                "source, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)");
    s.bind(1, m.dataset).bind(2, m.simulant).bind(3, m.observable).bind(4, m.conditions.dump()).bind(5, m.value);
    s.bind(6, m.uncertainty).bind(7, m.unit).bind(8, m.source).bind(9, unix_now_s());
    s.run();
    return db_.last_insert_rowid();
  });
}

std::vector<std::int64_t> MeasurementStore::add_all(const std::vector<Measurement>& ms) {
  return db_.transaction([&] {
    std::vector<std::int64_t> ids;
    for (const auto& m : ms) ids.push_back(add(m));
    return ids;
  });
}

std::optional<Measurement> MeasurementStore::get(std::int64_t id) const {
  Statement s(db_, std::string("SELECT ") + kColumns + " WHERE id = ?");
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return read_measurement(s);
}

std::vector<Measurement> MeasurementStore::list(const MeasurementQuery& q) const {
  std::string sql = std::string("SELECT ") + kColumns + " WHERE 1";
  if (q.dataset) sql += " AND dataset = ?";
  if (q.simulant) sql += " AND simulant = ?";
  if (q.observable) sql += " AND observable = ?";
  sql += " ORDER BY id";
  Statement s(db_, sql);
  int i = 1;
  if (q.dataset) s.bind(i++, *q.dataset);
  if (q.simulant) s.bind(i++, *q.simulant);
  if (q.observable) s.bind(i++, *q.observable);
  std::vector<Measurement> out;
  while (s.step()) out.push_back(read_measurement(s));
  return out;
}

std::vector<std::string> MeasurementStore::datasets() const {
  Statement s(db_, "SELECT DISTINCT dataset FROM measurements ORDER BY dataset");
  std::vector<std::string> out;
  while (s.step()) out.push_back(s.text(0));
  return out;
}

}  // namespace regocal
