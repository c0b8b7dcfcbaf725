#pragma once
// Lab measurements the models are calibrated against, grouped in named datasets: one row is one
// observed value (angle of repose, bulk density, shear strength, ...) under stated conditions.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "db/database.hpp"
#include "engine/config/config_reader.hpp"

namespace regocal {

struct Measurement {
  std::int64_t id = 0;                  // assigned by add
  std::string dataset;                  // e.g. "dissertation-ch4"
  std::optional<std::string> simulant;  // must be registered in SimulantStore when set
  std::string observable;               // e.g. "angle_of_repose"
  json conditions = json::object();     // e.g. {"normal_stress_Pa": 5e3}
  double value = 0.0;                   // in `unit`
  std::optional<double> uncertainty;    // one standard uncertainty, same unit, >= 0
  std::string unit;                     // e.g. "deg", "kg_m3", "Pa"
  std::string source;
  json to_json() const;
};

struct MeasurementQuery {
  std::optional<std::string> dataset;
  std::optional<std::string> simulant;
  std::optional<std::string> observable;
};

class MeasurementStore {
 public:
  explicit MeasurementStore(Database& db) : db_(db) {}
  // Validates (ConfigError naming the field) and stores; returns the new id.
  std::int64_t add(const Measurement& m);
  // All or nothing: one transaction for the whole list.
  std::vector<std::int64_t> add_all(const std::vector<Measurement>& ms);
  std::optional<Measurement> get(std::int64_t id) const;
  std::vector<Measurement> list(const MeasurementQuery& q = {}) const;  // by id
  std::vector<std::string> datasets() const;                             // distinct, sorted

 private:
  Database& db_;
};

}  // namespace regocal
