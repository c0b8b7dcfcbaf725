#include "service/common/calibration_output.hpp"

#include <cstdio>
#include <functional>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "engine/io/svg_plot.hpp"
#include "optimizer/calibration_plots.hpp"
#include "optimizer/diagnosis/diagnosis_markdown.hpp"
#include "optimizer/diagnosis/diagnosis_plots.hpp"
#include "service/common/run_output.hpp"

namespace regocal {

std::string write_calibration_result(json result, const std::vector<std::string>& plots, const std::string& dir) {
  result["plots"] = plots;
  const std::string path = (std::filesystem::path(dir) / "result.json").string();
  write_json_file(path, result);
  return path;
}

namespace {

// Runs `write` into a private temporary folder and returns what it wrote as {file name: text}.
std::map<std::string, std::string> render_into_temp(const std::function<std::vector<std::string>(const std::string&)>& write) {
  namespace fs = std::filesystem;
  std::random_device rd;
  const fs::path dir = fs::temp_directory_path() / ("regocal-plots-" + std::to_string(rd()) + std::to_string(rd()));
  ensure_directory(dir.string());
  std::map<std::string, std::string> out;
  try {
    for (const auto& name : write(dir.string())) {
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

}  // namespace

std::map<std::string, std::string> render_calibration_plots(const CalibrationResult& result, const JobSpec& spec) {
  return render_into_temp([&](const std::string& dir) { return write_calibration_plots(result, spec, dir); });
}

std::map<std::string, std::string> render_diagnosis_plots(const DiagnosisReport& report) {
  return render_into_temp([&](const std::string& dir) {
    std::vector<std::string> names;
    const json written = write_diagnosis_plots(report, dir);  // kept: items() refers into it
    for (const auto& [name, path] : written.items()) {
      names.push_back(std::filesystem::path(path.get<std::string>()).filename().string());
    }
    return names;
  });
}

std::string write_diagnosis_result(json report, const json& plot_files, const std::string& dir) {
  json plots = json::object();
  for (const auto& [name, file] : plot_files.items()) plots[name] = (std::filesystem::path(dir) / file.get<std::string>()).string();
  report["plots"] = plots;
  const std::string path = (std::filesystem::path(dir) / "diagnosis.json").string();
  write_json_file(path, report);
  write_text_file((std::filesystem::path(dir) / "report.md").string(), diagnosis_markdown(report));
  return path;
}

json inline_diagnosis_file(const std::string& path) {
  json spec_json = load_json_file(path);
  if (spec_json.is_object() && spec_json.contains("job_file")) {
    throw ConfigError("job_file", "put the job inline as 'job' to submit this diagnosis (the server reads no files)");
  }
  DiagnosisSpec spec = load_diagnosis_spec(path);  // resolves and checks the job's config_files as diagnose does
  if (!spec_json.contains("job") || !spec_json["job"].contains("experiments")) return spec_json;
  for (auto it = spec_json["job"]["experiments"].begin(); it != spec_json["job"]["experiments"].end(); ++it) {
    if (it.value().is_object() && it.value().contains("config_file")) it.value() = spec.job.experiments.at(it.key());
  }
  return spec_json;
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
