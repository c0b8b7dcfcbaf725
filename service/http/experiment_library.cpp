#include "service/http/experiment_library.hpp"

#include <map>

namespace regocal::http {

const std::map<std::string, std::string>& shipped_experiment_files();  // generated (shipped_experiments.cpp.in)

std::vector<std::string> shipped_experiment_names() {
  std::vector<std::string> names;
  for (const auto& [file, text] : shipped_experiment_files()) names.push_back(file.substr(0, file.size() - 5));
  return names;
}

namespace {

json shipped_config(const std::string& field, const json& ref) {
  if (!ref.is_string()) throw ConfigError(field, "must be the name of a shipped experiment config (a string)");
  const std::string name = ref.get<std::string>();
  auto it = shipped_experiment_files().find(name + ".json");
  if (it == shipped_experiment_files().end()) {
    std::string known;
    for (const auto& n : shipped_experiment_names()) known += (known.empty() ? "" : ", ") + n;
    throw ConfigError(field, "'" + name + "' is not a shipped experiment config; known: " + known);
  }
  return json::parse(it->second);
}

}  // namespace

json resolve_config_refs(json job, const std::string& prefix) {
  if (!job.is_object() || !job.contains("experiments") || !job["experiments"].is_object()) return job;  // the spec checks report it
  for (auto it = job["experiments"].begin(); it != job["experiments"].end(); ++it) {
    json& e = it.value();
    if (!e.is_object() || !e.contains("config_ref")) continue;
    const std::string field = prefix + "experiments." + it.key() + ".config_ref";
    if (e.size() != 1) throw ConfigError(field, "stands alone: put changes to the shipped config in the job's 'fixed' instead");
    e = shipped_config(field, e["config_ref"]);
  }
  return job;
}

}  // namespace regocal::http
