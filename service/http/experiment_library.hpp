#pragma once
// The shipped experiment library (configs/experiments/*.json, compiled into the binary) by name:
// a job may say {"config_ref": "repose_quick"} where it would put an inline config. Only these
// names resolve, never a path, so a client cannot make the server read its files.
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"

namespace regocal::http {

std::vector<std::string> shipped_experiment_names();  // sorted, without ".json"

// Replaces every experiments.<id> = {"config_ref": NAME} of a calibration job with the named
// config. ConfigError at `prefix` + "experiments.<id>.config_ref" for an unknown name (listing
// the known ones), a value that is not a string, or other fields beside it.
json resolve_config_refs(json job, const std::string& prefix = "");

}  // namespace regocal::http
