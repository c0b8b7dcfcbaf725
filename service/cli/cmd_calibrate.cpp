// regocal calibrate (JOB.json | --simulant SHEET.json [--fidelity quick|standard] [--plan]) --db FILE --out DIR
//                   [--threads N] [--budget N]
// Runs the surrogate-accelerated calibration of a job spec (optimizer/calibration.hpp). Every DEM
// run goes through the database's run cache, so repeated or resumed calibrations reuse runs. With
// --simulant the job is built from the sheet (service/common/simulant_job.hpp) and written to
// DIR/job.json first, so it can be read and rerun as `regocal calibrate DIR/job.json`. Under
// `mpirun -np N` the runs go to the worker ranks (service/common/mpi_farm.hpp, docs/scale_out.md).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <optional>
#include <sstream>

#include "engine/io/svg_plot.hpp"
#include "optimizer/calibration.hpp"
#include "optimizer/calibration_plots.hpp"
#include "service/cli/command.hpp"
#include "service/common/cached_engine.hpp"
#include "service/common/calibration_output.hpp"
#include "service/common/job_input.hpp"
#include "service/common/mpi_farm.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage =
    "calibrate (JOB.json | --simulant SHEET.json [--fidelity quick|standard] [--plan]) --db FILE --out DIR [--threads N] [--budget N]";

// What a job built from a sheet searches, solves and holds, before it runs.
void print_sheet_job(const json& job, const std::string& path) {
  std::cout << "job built from the sheet: " << path << "\n";
  for (const auto& p : job["parameters"]) {
    std::cout << "  " << (p.value("solve", "search") == "linear" ? "solved in closed form: " : "searched: ") << p["name"].get<std::string>() << "\n";
  }
  for (const auto& h : job.value("held_parameters", json::array())) {
    std::cout << "  held: " << h["name"].get<std::string>() << " = " << h["value"].get<double>() << " " << h["unit"].get<std::string>() << " ("
              << h["why"].get<std::string>() << ")\n";
  }
  for (const auto& m : job["_built_from_sheet"]["measurements_left_out"]) {
    std::cout << "  not a target: " << m["measurement"].get<std::string>() << " (" << m["why"].get<std::string>() << ")\n";
  }
}

// A two-fidelity job: each fidelity's points and, per co-kriged target, rho and the discrepancy
// (expensive = rho x cheap + delta) at the optimum.
void print_fidelities(const json& f) {
  std::cout << "  fidelities: " << f["cheap"]["points"].get<int>() << " cheap points (relative cost " << f["cheap"]["relative_cost"].get<double>()
            << "), " << f["expensive"]["points"].get<int>() << " expensive, " << f["cost_spent_points"].get<double>()
            << " expensive-point equivalents spent\n";
  for (const auto& t : f["targets"]) {
    if (!t["cokriged"].get<bool>()) continue;
    std::cout << "    " << t["name"].get<std::string>() << ": rho " << t["rho"].get<double>() << ", delta at the optimum "
              << t["delta_at_optimum"].get<double>() << " +- " << t["delta_sd_at_optimum"].get<double>() << " " << t["unit"].get<std::string>() << "\n";
  }
}

// The one progress line on stderr, redrawn in place by the calibration and by the farm's thread.
class ProgressLine {
 public:
  void set_text(std::string text) {
    std::lock_guard<std::mutex> g(mutex_);
    text_ = std::move(text);
    draw();
  }
  void set_farm(const FarmStatus& s) {
    std::lock_guard<std::mutex> g(mutex_);
    farm_ = s;
    if (!text_.empty()) draw();
  }

 private:
  void draw() const { std::cerr << "\r" << text_ << (farm_ ? ", " + farm_status_text(*farm_) : std::string()) << "   " << std::flush; }
  std::mutex mutex_;
  std::string text_;
  std::optional<FarmStatus> farm_;
};

// Listens to the farm for the life of the line (the farm outlives the command).
struct FarmListenerGuard {
  FarmListenerGuard(MpiFarmEvaluator* f, ProgressLine& line) : farm(f) {
    if (!farm) return;
    line.set_farm(farm->status());
    farm->set_status_listener([&line](const FarmStatus& s) { line.set_farm(s); });
  }
  ~FarmListenerGuard() {
    if (farm) farm->set_status_listener({});
  }
  FarmListenerGuard(const FarmListenerGuard&) = delete;
  FarmListenerGuard& operator=(const FarmListenerGuard&) = delete;
  MpiFarmEvaluator* farm;
};

int calibrate_command(const Args& args) {
  ArgParser p(args);
  int budget = 0;
  const CachedJobArgs a = read_job_or_sheet_args(p, "JOB.json", true, [&] { budget = p.integer_option("budget", 0, 1, 100000); });
  JobInput input = calibration_input(a.job, a.simulant, a.fidelity);
  if (budget > 0) input.job["budget"] = budget;
  JobSpec spec = parse_calibration_input(input);
  ensure_directory(a.out);
  if (!input.sheet.empty()) {
    const std::string job_path = (std::filesystem::path(a.out) / "job.json").string();
    write_text_file(job_path, input.job.dump(2) + "\n");
    print_sheet_job(input.job, job_path);
    if (a.plan_only) return 0;
  }
  CachedEngine cache(a.db);

  CalibrationOptions options;
  options.threads = a.threads;
  ProgressLine line;
  MpiFarmEvaluator* farm = mpi_farm();
  // Under mpirun: one point per worker rank when the job sets no batch_size (as one per core in a
  // single process), and the line shows the ranks busy and idle as they change.
  if (farm) options.default_batch_size = farm->worker_ranks();
  const FarmListenerGuard listening(farm, line);
  options.progress = [&line](const CalibrationProgress& pr) {
    std::ostringstream o;
    o << "eval " << pr.evaluations << "/" << pr.budget << " (" << pr.cached << " cached"
      << (pr.failed > 0 ? ", " + std::to_string(pr.failed) + " failed" : std::string()) << "), "
      << (pr.in_flight > 0 ? std::to_string(pr.in_flight) + " runs in flight, " : std::string()) << "best misfit "
      << (std::isfinite(pr.best_misfit) ? std::to_string(pr.best_misfit) : std::string("-")) << ", est. time left "
      << duration_text(pr.seconds_left) << " [" << pr.stage << "]";
    line.set_text(o.str());
  };
  CalibrationResult result = calibrate(spec, cache.evaluator(), options);
  std::cerr << "\n";

  json j = to_json(result);
  if (input.job.contains("_built_from_sheet")) j["built_from_sheet"] = input.job["_built_from_sheet"];
  const std::string result_path = write_calibration_result(j, write_calibration_plots(result, spec, a.out), a.out);

  std::cout << "calibration '" << spec.name << "': " << result.stop_reason << ", misfit " << result.misfit << " (threshold "
            << result.misfit_threshold << "), " << result.evaluations_simulated << " simulated, " << result.evaluations_cached
            << " cached\n";
  for (const auto& prm : result.parameters) {
    std::cout << "  " << prm.name << " = " << prm.value << " +- " << prm.stderr_ << " " << prm.unit << (prm.linear ? " (linear)" : "")
              << (prm.clipped ? " (clipped to bounds)" : "") << (prm.at_bound ? " (at bound)" : "")
              << (prm.at_trust_bound ? " (at the edge of the region the fit may search around the best DEM point)" : "")
              << (prm.determined ? "" : " (not determined by the targets)") << "\n";
    if (!prm.would_determine.empty()) std::cout << "      to determine it: " << prm.would_determine << "\n";
  }
  for (const auto& h : result.held_parameters) {
    std::cout << "  " << h["name"].get<std::string>() << " = " << h["value"].get<double>() << " " << h["unit"].get<std::string>()
              << " (held, not calibrated: " << h["why"].get<std::string>() << ")\n";
  }
  if (result.ridge.present) std::cout << "  ridge: " << result.ridge.breaker << "\n";
  if (result.fidelities.is_object()) print_fidelities(result.fidelities);
  const json& check = j["check"];
  if (!check["within_threshold"].get<bool>() && check.contains("largest_residual")) {
    std::cout << "  check: the DEM at the fitted optimum gives misfit " << result.misfit << ", above the threshold "
              << result.misfit_threshold << "; furthest off: " << check["largest_residual"]["target"].get<std::string>() << " ("
              << check["largest_residual"]["normalised_residual"].get<double>() << " sigma)";
    if (check["best_loop_misfit"].is_number()) std::cout << "; the loop's best DEM point had " << check["best_loop_misfit"].get<double>();
    std::cout << "\n";
  }
  if (result.evaluations_failed > 0) {
    std::cout << "  " << result.evaluations_failed << " evaluation(s) failed and were left out (result.json \"failures\"): "
              << result.failures.front()["experiment"].get<std::string>() << ": " << result.failures.front()["message"].get<std::string>() << "\n";
  }
  if (!result.check_failure.empty()) std::cout << "  check: the DEM run at the fitted optimum failed: " << result.check_failure << "\n";
  std::cout << "result: " << result_path << "\n";
  return 0;
}

const Command command("calibrate", kUsage, calibrate_command);

}  // namespace

}  // namespace regocal::cli
