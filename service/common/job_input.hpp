#pragma once
// What `regocal calibrate` and `regocal diagnose` run: a job file as written (config_file paths
// resolved from its directory by the job parser, {"config_ref": NAME} from the shipped library),
// or the job built from a simulant sheet (service/common/simulant_job.hpp).
#include <string>

#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/job_spec.hpp"

namespace regocal {

struct JobInput {
  json job;              // the job (or diagnosis spec) as JSON, before config_ref resolution
  std::string base_dir;  // where its config_file paths are relative to
  std::string sheet;     // the sheet it was built from ("" for a job file)
};

// Exactly one of `job_path` and `sheet_path` is non-empty. `fidelity` (calibration from a sheet;
// "" = "quick") is the recipe fidelity.
JobInput calibration_input(const std::string& job_path, const std::string& sheet_path, const std::string& fidelity);
JobInput diagnosis_input(const std::string& job_path, const std::string& sheet_path);

JobSpec parse_calibration_input(const JobInput& in);
DiagnosisSpec parse_diagnosis_input(const JobInput& in);

}  // namespace regocal
