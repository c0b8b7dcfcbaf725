#pragma once
// What would break a ridge of the calibration: which result field, not yet a target, varies along
// the ridge direction, or which experiment of the job has no target yet. One paragraph of text for
// result.json's ridge.breaker.
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "optimizer/calibration_runner.hpp"

namespace regocal::detail {

// Result fields that describe the run, not the physics (counts, timings, read-out internals): never
// proposed as targets.
bool bookkeeping_field(const std::string& dotted_field);

// u_opt: the optimum in unit-box coordinates of the searched parameters; direction_searched: the
// ridge direction over them; target_cosine: the largest |cos| between a current target's gradient
// and the ridge.
std::string ridge_breaker(const JobSpec& spec, const Runner& runner, const Eigen::VectorXd& u_opt,
                          const Eigen::VectorXd& direction_searched, const std::vector<std::string>& ridge_params,
                          double target_cosine);

}  // namespace regocal::detail
