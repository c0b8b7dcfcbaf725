#include "service/common/job_input.hpp"

#include <filesystem>

#include "service/common/simulant_job.hpp"
#include "service/http/experiment_library.hpp"

namespace regocal {

namespace {

JobInput from_file(const std::string& path) {
  return {load_json_file(path), std::filesystem::path(path).parent_path().string(), ""};
}

SimulantSheet read_sheet(const std::string& path) {
  try {
    return parse_simulant_sheet(load_json_file(path));
  } catch (const ConfigError& e) {
    throw ConfigError("", "simulant sheet " + path + ": " + e.what());  // e.what() names the field
  }
}

}  // namespace

JobInput calibration_input(const std::string& job_path, const std::string& sheet_path, const std::string& fidelity) {
  if (sheet_path.empty()) return from_file(job_path);
  return {calibration_job_from_sheet(read_sheet(sheet_path), fidelity.empty() ? "quick" : fidelity), ".", sheet_path};
}

JobInput diagnosis_input(const std::string& job_path, const std::string& sheet_path) {
  if (sheet_path.empty()) return from_file(job_path);
  return {diagnosis_spec_from_sheet(read_sheet(sheet_path)), ".", sheet_path};
}

JobSpec parse_calibration_input(const JobInput& in) { return parse_job_spec(http::resolve_config_refs(in.job), in.base_dir); }

DiagnosisSpec parse_diagnosis_input(const JobInput& in) {
  json spec = in.job;
  if (spec.is_object() && spec.contains("job")) spec["job"] = http::resolve_config_refs(spec["job"], "job.");
  return parse_diagnosis_spec(spec, in.base_dir);
}

}  // namespace regocal
