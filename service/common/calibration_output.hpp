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

namespace regocal {

// Writes `result` with "plots": `plots` as DIR/result.json; returns its path.
std::string write_calibration_result(json result, const std::vector<std::string>& plots, const std::string& dir);

// The plots of write_calibration_plots as {file name: SVG text}, for a server that keeps them
// with the job instead of in a folder (rendered in a private temporary folder, removed after).
std::map<std::string, std::string> render_calibration_plots(const CalibrationResult& result, const JobSpec& spec);

// A job file as the server takes it: every experiment's {"config_file": ...} replaced by the
// config it names, resolved exactly as `regocal calibrate` resolves it (load_job_spec, relative to
// the job file). The file is checked as calibrate checks it, so a bad job fails here, not remotely.
json inline_job_file(const std::string& path);

// "12 s", "7 min", "1.5 h"; "?" for a negative (unknown) time.
std::string duration_text(double seconds);

}  // namespace regocal
