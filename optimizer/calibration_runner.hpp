#pragma once
// Everything the calibration needs to run configs and read results: the job's experiments at a
// unit-box point, through the Evaluator, with a memo (a config already run is never requested
// again), the counts for the progress report and every result kept for the ridge breaker.
#include <Eigen/Dense>
#include <chrono>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "optimizer/calibration.hpp"

namespace regocal::detail {

class Runner {
 public:
  Runner(const JobSpec& spec, Evaluator& ev, const CalibrationOptions& options);

  std::vector<int> searched;  // indices of the searched (not linear) parameters
  std::function<double(const Eigen::VectorXd&)> misfit_fn;  // for the progress report
  int requested = 0, cached = 0, simulated = 0;
  double best_misfit = std::numeric_limits<double>::infinity();
  std::map<std::string, std::vector<std::pair<Eigen::VectorXd, json>>> results;  // experiment -> (u, result)

  // Parameter values (spec order) at unit-box point u of the searched ones; linear at their reference.
  std::vector<double> values_at(const Eigen::VectorXd& u) const;

  // Runs every target experiment at each point (a non-zero seed offset runs another noise seed);
  // returns per point the target outputs (linear parameters at their reference). `raw`, when
  // given, receives the last point's evaluations by experiment id.
  std::vector<Eigen::VectorXd> run(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& seed_offsets,
                                   const std::string& stage, std::map<std::string, json>* raw = nullptr);

  void report(const std::string& stage);

  size_t experiments() const { return experiments_.size(); }

 private:
  std::vector<json> configs_at(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& seed_offsets) const;
  // Evaluates the configs not run before; returns the evaluation of every config, in order.
  std::vector<Evaluation> evaluate_new(const std::vector<json>& configs);
  Eigen::VectorXd target_outputs(const std::map<std::string, const json*>& by_experiment) const;

  const JobSpec& spec_;
  Evaluator& ev_;
  const CalibrationOptions& options_;
  std::vector<std::string> experiments_;
  RunContext context_;
  std::map<std::string, Evaluation> memo_;  // config dump -> evaluation
  std::chrono::steady_clock::time_point start_;
};

}  // namespace regocal::detail
