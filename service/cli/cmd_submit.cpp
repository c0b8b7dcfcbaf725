// regocal submit JOB.json --server URL [--token-file F] [--wait --out DIR] [--poll-s S]
// Submits a calibration job file to a running `regocal serve`, with every experiment's
// config_file inlined exactly as `regocal calibrate` resolves it (the server reads no files of the
// client). --wait follows the job with a progress line and, when it succeeds, leaves result.json
// and the SVG plots in DIR, the files `regocal calibrate --out DIR` leaves. A diagnosis spec
// (configs/jobs/diagnose_*.json) goes the same way to /v1/diagnoses and leaves diagnosis.json,
// report.md and its plots, as `regocal diagnose --out DIR` does.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <iostream>
#include <thread>

#include <unistd.h>

#include "service/cli/command.hpp"
#include "service/common/api_client.hpp"
#include "service/common/calibration_output.hpp"
#include "engine/io/svg_plot.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage = "submit JOB.json --server URL [--token-file F] [--wait --out DIR] [--poll-s S]  (token also from $REGOCAL_TOKEN)";

std::string number_text(const json& v) {
  if (!v.is_number()) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v.get<double>());
  return buf;
}

// "eval 4/12 (1 cached), best misfit 3.2, est. time left 40 s [search]" from a job's progress;
// "[fit] ... (12 evaluations, 3 cached)" from a diagnosis's.
std::string progress_line(const json& job) {
  const json& p = job.contains("progress") && job["progress"].is_object() ? job["progress"] : json::object();
  std::string line = "job " + std::to_string(job.value("id", 0)) + " " + job.value("state", std::string("?"));
  if (!p.contains("evaluations_budget") && p.contains("stage")) {  // a diagnosis: stages, no budget
    line += ": [" + p.value("stage", std::string("?")) + "] " + p.value("message", std::string()) + " (" +
            std::to_string(p.value("evaluations_done", 0)) + " evaluations, " + std::to_string(p.value("evaluations_cached", 0)) + " cached)";
  } else if (p.contains("evaluations_done")) {
    line += ": eval " + std::to_string(p.value("evaluations_done", 0)) + "/" + std::to_string(p.value("evaluations_budget", 0)) + " (" +
            std::to_string(p.value("evaluations_cached", 0)) + " cached)";
    if (p.value("evaluations_in_flight", 0) > 0) line += ", " + std::to_string(p.value("evaluations_in_flight", 0)) + " runs in flight";
    line += ", best misfit " + number_text(p.value("best_misfit", json(nullptr)));
    const json t = p.value("time_left_s", json(nullptr));
    line += ", est. time left " + (t.is_number() ? duration_text(t.get<double>()) : std::string("?"));
    line += " [" + p.value("stage", std::string("?")) + "]";
  }
  return line;
}

// Polls until the job leaves queued/running; prints the progress line (rewritten on a terminal).
json follow(ApiClient& api, const std::string& url, double poll_s) {
  const bool tty = isatty(STDERR_FILENO) != 0;
  std::string last;
  while (true) {
    json job = api.get(url);
    const std::string line = progress_line(job);
    if (line != last) {
      std::cerr << (tty ? "\r\033[K" : "") << line << (tty ? "" : "\n") << std::flush;
      last = line;
    }
    const std::string state = job.value("state", std::string());
    if (state != "queued" && state != "running") {
      if (tty) std::cerr << "\n";
      return job;
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(poll_s));
  }
}

// Fetches a plot of a finished job into DIR. The name becomes a file: a plain file name only,
// whatever the server says.
void fetch_plot(ApiClient& api, const json& job, const std::string& n, const std::string& out) {
  const bool plain = !n.empty() && n[0] != '.' && std::all_of(n.begin(), n.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
  if (!plain) throw std::runtime_error("the server named a plot '" + n + "', which is not a plain file name; not written");
  write_text_file(out + "/" + n, api.get_text(job.at("url").get<std::string>() + "/plots/" + n));
}

// result.json and the plots, through the writer `regocal calibrate` uses.
std::string write_job_output(ApiClient& api, const json& job, const std::string& out) {
  ensure_directory(out);
  json result = job.at("result");
  std::vector<std::string> plots;
  if (result.contains("plots")) {
    for (const auto& name : result["plots"]) {
      fetch_plot(api, job, name.get<std::string>(), out);
      plots.push_back(name.get<std::string>());
    }
  }
  return write_calibration_result(result, plots, out);
}

// diagnosis.json, report.md and the plots, through the writer `regocal diagnose` uses.
std::string write_diagnosis_output(ApiClient& api, const json& job, const std::string& out) {
  ensure_directory(out);
  json report = job.at("result");
  json files = report.contains("plots") && report["plots"].is_object() ? report["plots"] : json::object();
  for (const auto& [name, file] : files.items()) fetch_plot(api, job, file.get<std::string>(), out);
  report.erase("plots");
  return write_diagnosis_result(report, files, out);
}

int submit_command(const Args& args) {
  ArgParser p(args);
  const std::string server = required(p.option("server"), "--server URL is required (the URL `regocal serve` printed)");
  const auto token_file = p.option("token-file");
  const bool wait = p.flag("wait");
  const auto out = p.option("out");
  const double poll_s = p.number_option("poll-s", 1.0, 0.05, 60.0, "seconds");
  const std::string job_file = p.single_positional("JOB.json");
  if (wait && !out) throw UsageError("--wait needs --out DIR (where result.json and the plots go, as for calibrate)");
  if (out && !wait) throw UsageError("--out DIR applies with --wait");

  // A diagnosis spec (it holds the job of its base model) goes to /v1/diagnoses, a job to /v1/jobs.
  const json raw = load_json_file(job_file);
  const bool diagnosis = raw.is_object() && (raw.contains("job") || raw.contains("job_file"));
  json body = diagnosis ? inline_diagnosis_file(job_file) : inline_job_file(job_file);
  ApiClient api(server, read_token(token_file));
  json accepted = api.post(diagnosis ? "/v1/diagnoses" : "/v1/jobs", body);
  const std::string url = accepted.at("url").get<std::string>();
  std::cout << "submitted job " << accepted.at("id").get<long>() << ": " << server << url << std::endl;
  if (!wait) return 0;

  json done = follow(api, url, poll_s);
  const std::string state = done.value("state", std::string());
  if (state != "succeeded") {
    std::cerr << "regocal submit: job " << accepted.at("id").get<long>() << " " << state
              << (done.contains("error") && done["error"].is_string() ? ": " + done["error"].get<std::string>() : std::string()) << "\n";
    return 1;
  }
  if (diagnosis) {
    std::cout << "result: " << write_diagnosis_output(api, done, *out) << " (report: " << *out << "/report.md)\n";
    return 0;
  }
  const json& r = done["result"];
  std::cout << "calibration '" << r.value("name", std::string()) << "': " << r.value("stop_reason", std::string()) << ", misfit "
            << number_text(r.value("misfit", json(nullptr))) << " (threshold " << number_text(r.value("misfit_threshold", json(nullptr))) << ")\n";
  std::cout << "result: " << write_job_output(api, done, *out) << "\n";
  return 0;
}

const Command command("submit", kUsage, submit_command);

}  // namespace

}  // namespace regocal::cli
