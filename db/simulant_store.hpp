#pragma once
// Named regolith simulants (LHS-1, JSC-1A, ...) and their material data.
#include <optional>
#include <string>
#include <vector>

#include "db/database.hpp"
#include "engine/config/config_reader.hpp"

namespace regocal {

struct Simulant {
  std::string name;     // 1..64 characters of [A-Za-z0-9_.-]
  json data;            // material data object, SI units in every field name (density_kg_m3, ...)
  std::string source;   // where the data comes from (paper, data sheet)
  double created_at_s = 0.0;
  json to_json() const;
};

class SimulantStore {
 public:
  explicit SimulantStore(Database& db) : db_(db) {}
  // Throws ConfigError("name") for a bad or already registered name, ConfigError("data") when
  // data is not an object.
  void add(const std::string& name, const json& data, const std::string& source);
  std::optional<Simulant> get(const std::string& name) const;
  std::vector<Simulant> list() const;  // by name

 private:
  Database& db_;
};

}  // namespace regocal
