#include "service/common/calibration_output.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "optimizer/calibration_plots.hpp"
#include "service/common/run_output.hpp"

namespace regocal {

std::string write_calibration_result(json result, const std::vector<std::string>& plots, const std::string& dir) {
  result["plots"] = plots;
  const std::string path = (std::filesystem::path(dir) / "result.json").string();
  write_json_file(path, result);
  return path;
}

std::map<std::string, std::string> render_calibration_plots(const CalibrationResult& result, const JobSpec& spec) {
  namespace fs = std::filesystem;
  std::random_device rd;
  const fs::path dir = fs::temp_directory_path() / ("regocal-plots-" + std::to_string(rd()) + std::to_string(rd()));
  ensure_directory(dir.string());
  std::map<std::string, std::string> out;
  try {
    for (const auto& name : write_calibration_plots(result, spec, dir.string())) {
      std::ifstream f(dir / name, std::ios::binary);
      std::stringstream ss;
      ss << f.rdbuf();
      out[name] = ss.str();
    }
  } catch (...) {
    std::error_code ec;
    fs::remove_all(dir, ec);
    throw;
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  return out;
}

json inline_job_file(const std::string& path) {
  JobSpec spec = load_job_spec(path);  // resolves and checks every config_file as calibrate does
  json job = load_json_file(path);
  for (auto it = job["experiments"].begin(); it != job["experiments"].end(); ++it) {
    if (it.value().is_object() && it.value().contains("config_file")) it.value() = spec.experiments.at(it.key());
  }
  return job;
}

std::string duration_text(double s) {
  if (s < 0) return "?";
  char buf[32];
  if (s < 120) std::snprintf(buf, sizeof buf, "%.0f s", s);
  else if (s < 7200) std::snprintf(buf, sizeof buf, "%.0f min", s / 60.0);
  else std::snprintf(buf, sizeof buf, "%.1f h", s / 3600.0);
  return buf;
}

}  // namespace regocal
