#pragma once
// What a calibration leaves in its output folder, whether it ran here (`regocal calibrate`) or on
// a server (`regocal submit --wait`): result.json (the to_json(CalibrationResult) object with the
// names of the plots under "plots") beside the SVG plots. One writer, so both commands leave the
// same files.
#include <map>
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"
#include "optimizer/calibration.hpp"
#include "optimizer/diagnosis/diagnosis.hpp"

namespace regocal {

// Writes `result` with "plots": `plots` as DIR/result.json; returns its path.
std::string write_calibration_result(json result, const std::vector<std::string>& plots, const std::string& dir);

// The plots of write_calibration_plots / write_diagnosis_plots as {file name: SVG text}, for a
// server that keeps them with the job instead of in a folder (rendered in a private temporary
// folder, removed after).
std::map<std::string, std::string> render_calibration_plots(const CalibrationResult& result, const JobSpec& spec);
std::map<std::string, std::string> render_diagnosis_plots(const DiagnosisReport& report);

// What `regocal diagnose` leaves in its folder, wherever the diagnosis ran: diagnosis.json (the
// report with "plots": {name: path of its file in DIR}) and report.md (diagnosis_markdown).
// `plot_files`: {name: file name in DIR}. Returns the path of diagnosis.json.
std::string write_diagnosis_result(json report, const json& plot_files, const std::string& dir);

// A diagnosis spec file as the server takes it: its inline job's config_file references replaced
// by the configs, resolved as `regocal diagnose` resolves them (load_diagnosis_spec). A spec
// with "job_file" is refused (UsageError-like ConfigError on job_file): inline the job.
json inline_diagnosis_file(const std::string& path);

// A job file as the server takes it: every experiment's {"config_file": ...} replaced by the
// config it names, resolved exactly as `regocal calibrate` resolves it (load_job_spec, relative to
// the job file). The file is checked as calibrate checks it, so a bad job fails here, not remotely.
json inline_job_file(const std::string& path);

// "12 s", "7 min", "1.5 h"; "?" for a negative (unknown) time.
std::string duration_text(double seconds);

}  // namespace regocal
