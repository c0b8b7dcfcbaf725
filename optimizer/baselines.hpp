#pragma once
// Baselines for the benchmark of the surrogate loop (DEM evaluations to an answer, docs/calibration.md
// "Benchmark"): NLopt BOBYQA run directly on the DEM, and the best of N Latin-hypercube points.
// Same job spec, same Evaluator, same misfit (chi^2 with linear parameters profiled) as
// calibrate(); each keeps its points, so that its answer after n of them can be judged with the
// calibration's own errors (baseline_estimate).
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "engine/evaluator/evaluator.hpp"
#include "optimizer/calibration.hpp"
#include "optimizer/job_spec.hpp"

namespace regocal {

struct BaselineResult {
  std::string method;                  // "bobyqa" or "lhs"
  int evaluations = 0;                 // DEM evaluations requested
  double best_misfit = 0.0;
  std::vector<double> best_values;     // searched parameters (spec order, linear ones omitted)
  std::vector<double> misfit_history;  // misfit per point
  int evaluations_to_threshold = -1;   // first evaluation count with misfit <= threshold, -1 = never
  // Every successful point in the order run (failed ones are left out, as the loop leaves them):
  // unit-box coordinates of the searched parameters, target outputs (linear parameters at their
  // reference), their noise variance (seed_sd^2 / S of a replicated run; NaN where none), its
  // misfit, and the DEM evaluations requested up to and including it.
  Eigen::MatrixXd points, outputs, noise_variance;
  std::vector<double> point_misfit;
  std::vector<int> evaluations_at;
};

// A baseline's answer after its first `points` successful points (>= 2), judged as the calibration
// judges its own: the point of smallest DEM misfit so far, with the errors of the surrogate
// posterior on GPs fitted to those points and the threshold of their pooled noise floor
// (estimate_at, calibration.hpp).
struct BaselineEstimate {
  PointEstimate estimate;
  double misfit = 0.0;  // DEM misfit of the answer
  int evaluations = 0;  // DEM evaluations requested up to the last of those points
};
BaselineEstimate baseline_estimate(const JobSpec& spec, const BaselineResult& result, int points);

// BOBYQA from the centre of the box (unit-box coordinates, initial step 0.25) until
// `max_evaluations` DEM evaluations or convergence.
BaselineResult run_direct_bobyqa(const JobSpec& spec, Evaluator& evaluator, int max_evaluations, double misfit_threshold,
                                 int threads = 0);
// The best of `n` points of a seeded maximin Latin hypercube (spec.seed).
BaselineResult run_lhs_best_of_n(const JobSpec& spec, Evaluator& evaluator, int n, double misfit_threshold, int threads = 0);

}  // namespace regocal
