#pragma once
// The Ceres settings shared by the optimizer's least-squares fits (the surrogate fit in
// least_squares.cpp, the response laws in fit/response_laws.cpp): trust region with dense QR, which
// suits their handful of parameters, and one tolerance for the function, gradient and parameter
// changes.
#include <ceres/ceres.h>

namespace regocal {

inline ceres::Solver::Options dense_qr_options(int max_iterations, double tolerance) {
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = max_iterations;
  options.function_tolerance = tolerance;
  options.parameter_tolerance = tolerance;
  options.gradient_tolerance = tolerance;
  return options;
}

// Bounds lower <= params[index] <= upper of one parameter block.
inline void set_parameter_bounds(ceres::Problem& problem, double* params, int index, double lower, double upper) {
  problem.SetParameterLowerBound(params, index, lower);
  problem.SetParameterUpperBound(params, index, upper);
}

}  // namespace regocal
