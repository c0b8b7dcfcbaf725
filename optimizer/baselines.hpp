#pragma once
// Baselines for the benchmark of the surrogate loop (DEM evaluations to reach the target misfit):
// NLopt BOBYQA run directly on the DEM, and the best of N Latin-hypercube points. Same job spec,
// same Evaluator, same misfit (chi^2 with linear parameters profiled) as calibrate().
#include <string>
#include <vector>

#include "engine/evaluator/evaluator.hpp"
#include "optimizer/job_spec.hpp"

namespace regocal {

struct BaselineResult {
  std::string method;                  // "bobyqa" or "lhs"
  int evaluations = 0;                 // DEM evaluations requested
  double best_misfit = 0.0;
  std::vector<double> best_values;     // searched parameters (spec order, linear ones omitted)
  std::vector<double> misfit_history;  // misfit per point
  int evaluations_to_threshold = -1;   // first evaluation count with misfit <= threshold, -1 = never
};

// BOBYQA from the centre of the box (unit-box coordinates, initial step 0.25) until
// `max_evaluations` DEM evaluations or convergence.
BaselineResult run_direct_bobyqa(const JobSpec& spec, Evaluator& evaluator, int max_evaluations, double misfit_threshold,
                                 int threads = 0);
// The best of `n` points of a seeded maximin Latin hypercube (spec.seed).
BaselineResult run_lhs_best_of_n(const JobSpec& spec, Evaluator& evaluator, int n, double misfit_threshold, int threads = 0);

}  // namespace regocal
