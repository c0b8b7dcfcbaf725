#pragma once
// What the queue runs. The jobs table holds two kinds of job, told apart by the stored spec:
//  - calibration: the job spec exactly as `regocal calibrate` reads it (optimizer/job_spec.hpp);
//  - simulation:  {"simulation": CONFIG}, one DEM evaluation (POST /v1/simulations);
//  - diagnosis:   {"diagnosis": SPEC}, a model-gap diagnosis exactly as `regocal diagnose` reads it
//    (optimizer/diagnosis/diagnosis.hpp), POST /v1/diagnoses.
// A calibration spec can never look like a wrapper: parse_job_spec rejects unknown top-level
// fields. A new kind adds a wrapper key here, a runner, and its routes.
#include <functional>
#include <stdexcept>
#include <string>

#include "db/job_store.hpp"
#include "engine/evaluator/evaluator.hpp"
#include "optimizer/job_spec.hpp"
#include "service/http/limits.hpp"

namespace regocal::http {

enum class JobKind { calibration, simulation, diagnosis };
JobKind job_kind(const json& stored_spec);
json simulation_job_spec(const json& config);
json diagnosis_job_spec(const json& spec);  // {"diagnosis": spec, "simulant": spec.simulant if given}

// Submission checks; throw ConfigError naming the field. Configs must be inline: a job spec's
// "config_file" would let a client make the server read its files, so it is refused.
JobSpec validate_calibration_spec(const json& spec, const RequestLimits& limits);
json validate_simulation_config(const json& config, const RequestLimits& limits);  // -> canonical form
// A diagnosis spec with an inline "job" (no "job_file", no "config_file"): its job passes the
// calibration checks (fields prefixed "job."), and its refit budget the server's budget limit.
void validate_diagnosis_spec(const json& spec, const RequestLimits& limits);

// Thrown at an evaluation boundary, or out of a run stopped mid-way, when the job must stop:
// cancelled by a client, over its wall-clock limit (the job then fails), or the server is shutting
// down (then the job goes back to the queue instead of being cancelled).
class JobInterrupted : public std::runtime_error {
 public:
  JobInterrupted(bool shutdown, const std::string& message, bool wall_limit = false)
      : std::runtime_error(message), shutdown_(shutdown), wall_limit_(wall_limit) {}
  bool shutdown() const { return shutdown_; }
  bool wall_limit() const { return wall_limit_; }

 private:
  bool shutdown_;
  bool wall_limit_;
};

// What a runner gets: an evaluator that goes through the run cache and stops at boundaries, the
// threads it may use, and a sink for progress reports (stored in jobs.progress).
struct JobContext {
  Evaluator& evaluator;
  int threads = 1;
  std::function<void(const json&)> report;
};
// Runs one job to completion and returns its result object (stored in jobs.result).
using JobRunner = std::function<json(const Job&, JobContext&)>;

// Calibration: optimizer::calibrate; the result is to_json(CalibrationResult), the object the CLI
// writes to result.json with "plots" (their names), plus the SVG texts under kPlotSvgsKey, which
// the job views leave out (they are served one by one).
inline constexpr const char* kPlotSvgsKey = "plot_svgs";
json run_calibration_job(const Job& job, JobContext& context);
// Simulation: {"key", "cached", "result"}.
json run_simulation_job(const Job& job, JobContext& context);
// Diagnosis: to_json(DiagnosisReport), the object the CLI writes to diagnosis.json (without "plots").
json run_diagnosis_job(const Job& job, JobContext& context);

}  // namespace regocal::http
