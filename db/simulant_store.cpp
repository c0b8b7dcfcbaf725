#include "db/simulant_store.hpp"

#include <cctype>

namespace regocal {

namespace {

Simulant read_simulant(const Statement& s) {
  return Simulant{s.text(0), json::parse(s.text(1)), s.text(2), s.real(3)};
}

}  // namespace

json Simulant::to_json() const {
  return {{"name", name}, {"data", data}, {"source", source}, {"created_at", iso8601_utc(created_at_s)}};
}

void SimulantStore::add(const std::string& name, const json& data, const std::string& source) {
  bool ok = !name.empty() && name.size() <= 64;
  for (char c : name) {
    ok = ok && (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '-');
  }
  if (!ok) throw ConfigError("name", "'" + name + "' must be 1..64 characters of A-Z a-z 0-9 _ . -");
  if (!data.is_object()) throw ConfigError("data", "simulant material data must be a JSON object");
  db_.transaction([&] {
    Statement exists(db_, "SELECT 1 FROM simulants WHERE name = ?");
    exists.bind(1, name);
    if (exists.step()) throw ConfigError("name", "simulant '" + name + "' already exists");
    Statement s(db_, "INSERT INTO simulants (name, data, source, created_at) VALUES (?, ?, ?, ?)");
    s.bind(1, name).bind(2, data.dump()).bind(3, source).bind(4, unix_now_s());
    s.run();
  });
}

std::optional<Simulant> SimulantStore::get(const std::string& name) const {
  Statement s(db_, "SELECT name, data, source, created_at FROM simulants WHERE name = ?");
  s.bind(1, name);
  if (!s.step()) return std::nullopt;
  return read_simulant(s);
}

std::vector<Simulant> SimulantStore::list() const {
  Statement s(db_, "SELECT name, data, source, created_at FROM simulants ORDER BY name");
  std::vector<Simulant> out;
  while (s.step()) out.push_back(read_simulant(s));
  return out;
}

}  // namespace regocal
