#pragma once
// Everything the calibration needs to run configs and read results: the job's experiments at a
// unit-box point, through the Evaluator, with a memo (a config already run is never requested
// again), the counts for the progress report and every result kept for the ridge breaker.
//
// A run that fails (a SimulationError: a blow-up that survived the evaluator's retries, a stage
// that timed out) fails its point, not the job: the point's Observation carries the message and
// the loop goes on without it. A cancelled job and a bad config (ConfigError) still end the job.
#include <Eigen/Dense>
#include <chrono>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "optimizer/bayes_loop.hpp"
#include "optimizer/calibration.hpp"

namespace regocal::detail {

class Runner {
 public:
  Runner(const JobSpec& spec, Evaluator& ev, const CalibrationOptions& options);

  std::vector<int> searched;  // indices of the searched (not linear) parameters
  std::function<double(const Eigen::VectorXd&)> misfit_fn;  // for the progress report
  int requested = 0, cached = 0, simulated = 0, failed = 0;
  // DEM evaluations requested, in expensive-fidelity runs: a run of the cheap fidelity counts
  // relative_cost x (experiments per point) / (cheap experiments per point); = requested without one.
  double cost = 0.0;
  // One per failed config: {stage, experiment (job id), parameters (name: value), seed_offset, message}.
  std::vector<json> failures;
  double best_misfit = std::numeric_limits<double>::infinity();
  std::map<std::string, std::vector<std::pair<Eigen::VectorXd, json>>> results;  // experiment -> (u, result)

  // Parameter values (spec order) at unit-box point u of the searched ones; linear at their reference.
  std::vector<double> values_at(const Eigen::VectorXd& u) const;

  // Runs every target experiment at each point (a non-zero seed offset runs another noise seed);
  // returns per point the target outputs (linear parameters at their reference), with their noise
  // variance where an experiment ran replicates (seed_sd^2 / S, NaN for the other targets), or
  // the failure. `raw`, when given, receives the last point's evaluations by experiment id.
  // `fidelities`, when given, says per point which fidelity runs: a cheap point runs only the
  // cheap fidelity's experiments, and its other targets are NaN.
  std::vector<Observation> run(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& seed_offsets,
                               const std::string& stage, std::map<std::string, json>* raw = nullptr,
                               const std::vector<Fidelity>* fidelities = nullptr);

  void report(const std::string& stage);

  size_t experiments() const { return experiments_.size(); }
  const JobSpec& spec() const { return spec_; }

 private:
  // One DEM config of the batch: which point, which experiment, at which fidelity.
  struct PlannedRun {
    size_t point = 0;
    std::string experiment;
    bool cheap = false;
    json config;
  };
  std::vector<PlannedRun> plan(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& seed_offsets,
                               const std::vector<Fidelity>* fidelities) const;
  // Evaluates the configs not run before; returns the evaluation of every config, in order (a
  // failed one has an empty result and its message in failure_of_).
  std::vector<Evaluation> evaluate_new(const std::vector<PlannedRun>& runs, const std::string& stage);
  // After a batch failed: each of its configs on its own, so one failure costs only its point.
  std::vector<Evaluation> evaluate_one_by_one(const std::vector<json>& configs);
  void record_failure(const Eigen::VectorXd& u, int seed_offset, const std::string& experiment, const std::string& stage,
                      const std::string& message);
  Observation target_outputs(const std::map<std::string, const json*>& by_experiment) const;

  const JobSpec& spec_;
  Evaluator& ev_;
  const CalibrationOptions& options_;
  std::vector<std::string> experiments_;
  std::vector<std::string> cheap_experiments_;  // run at a cheap point (job order)
  double cheap_run_cost_ = 0.0;                 // one cheap run's cost in expensive runs
  RunContext context_;
  std::map<std::string, Evaluation> memo_;  // config dump -> evaluation
  std::map<std::string, std::string> failure_of_;  // config dump -> message of its failed run
  std::set<std::string> reported_failures_;        // config dumps already in `failures`
  int in_flight_ = 0;  // DEM runs going on now, replicate seeds counted (for the progress report)
  std::chrono::steady_clock::time_point start_;
};

}  // namespace regocal::detail
