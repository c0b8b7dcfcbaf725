#pragma once
// A human-readable Markdown report of a diagnosis (the JSON of to_json(DiagnosisReport)): where the
// gap lies, the ranked effects with their scores, the shrinkage on held-out targets, what stays
// unattributed and which experiment would separate confounded effects. `regocal diagnose` writes it
// beside diagnosis.json; docs/diagnosis.md embeds the one of the shipped LHS-1 run.
#include <nlohmann/json.hpp>

#include <string>

namespace regocal {

// `report` is the object written to diagnosis.json (plots optional). Throws nlohmann::json
// exceptions when a required field is missing.
std::string diagnosis_markdown(const nlohmann::json& report);

}  // namespace regocal
