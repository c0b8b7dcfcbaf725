#pragma once
// Surrogate-accelerated calibration of DEM parameters against measured targets. The library entry
// point used by `regocal calibrate` and the HTTP service. All DEM runs go through the Evaluator.
//  1. searched parameters: Bayesian loop (optimizer/bayes_loop.hpp) on chi^2 = sum(((sim_i - t_i)/s_i)^2)
//     with one GP per target; linear parameters (`"solve": "linear"`) are profiled out in closed
//     form inside the misfit (optimizer/linear_parameter.hpp), never searched;
//  2. Ceres least squares on the surrogate means from the incumbent -> values, the Jacobian and
//     the ridge diagnosis with the target that would break the ridge; the searched parameters'
//     standard errors and correlations from the surrogate posterior (surrogate_posterior.hpp: the
//     targets' likelihood with the surrogates' own variance in it, summed over the box), the
//     linear parameters' from their closed-form solve;
//  3. a check evaluation of the DEM at the optimum, reported beside the surrogate prediction; the
//     linear parameters are solved from its simulated fields.
#include <Eigen/Dense>
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "engine/evaluator/evaluator.hpp"
#include "optimizer/gp.hpp"
#include "optimizer/surrogate.hpp"
#include "optimizer/job_spec.hpp"

namespace regocal {

struct CalibrationProgress {
  int evaluations = 0;  // DEM evaluations requested so far (cached ones included)
  int budget = 0;
  int cached = 0;
  int failed = 0;     // evaluations whose run failed (their points are left out, the job goes on)
  int in_flight = 0;  // DEM runs going on now: the batch's points x experiments x replicate seeds
  double best_misfit = 0.0;
  double seconds_left = -1.0;  // estimate from the mean time per evaluation; < 0 = unknown
  std::string stage;           // "design", "noise", "search", "check"
};

struct CalibrationOptions {
  int threads = 0;  // passed to every evaluation (0 = all cores)
  // Points per batch when the job sets no batch_size; 0 = one per thread (`threads`, or the
  // cores). An evaluator whose runs go elsewhere (the MPI farm) sets one point per worker rank.
  int default_batch_size = 0;
  std::function<void(const CalibrationProgress&)> progress;
  const std::atomic<bool>* cancel = nullptr;  // stops the loop after the current batch
  bool check_evaluation = true;               // run the DEM at the optimum
};

struct ParameterEstimate {
  std::string name, unit;
  double value = 0.0, stderr_ = 0.0;
  double lower = 0.0, upper = 0.0;
  bool linear = false;
  bool log_scale = false;
  bool clipped = false;   // linear parameter: least-squares value lay outside the bounds
  bool at_bound = false;  // searched parameter: the estimate sits on a bound
  // Searched parameter: the estimate sits on the edge of the region around the loop's best DEM
  // point that the final fit may not leave (0.15 of the range): the surrogates would go further.
  bool at_trust_bound = false;
  // Whether the targets determine it (parameter_determined below).
  bool determined = false;
  // When not determined: what measurement would (what_would_determine below); empty otherwise.
  std::string would_determine = {};
};

// The rule "the targets determine this parameter": a finite standard error no wider than 15 % of
// the search range (searched on a log scale: stderr / value no wider than 15 % of ln(upper /
// lower)), or for a linear parameter, solved in closed form over a range of decades, within 20 %
// of its value. 15 % of the range is the efficiency benchmark's bar (docs/calibration.md), 20 % the
// wear coefficient's in the calibration issue. A parameter on a ridge fails it.
bool parameter_determined(const ParameterEstimate& p);

// One target's part in what is known about a parameter: its share of the parameter's Fisher
// information (J_jp^2 over the sum over targets, J whitened by each target's sqrt(sigma^2 + noise))
// and the two parts of its uncertainty, the lab's sigma and the DEM's seed noise (sd of the mean).
struct TargetInformation {
  std::string name;
  double share = 0.0, sigma = 0.0, noise_sd = 0.0;
};

// For a parameter that fails parameter_determined: the factor its error must shrink by, the target
// most of its information comes from, and what would shrink that target's uncertainty enough on
// its own: a lab reading with a smaller sigma where the lab's sigma dominates, more seeds (the
// factor given) where the DEM's seed noise does, both where neither alone suffices. Errors scale
// with the targets' uncertainties (to first order), so this is a guide, not a guarantee; a ridge
// (result.json "ridge") names the target that would break a trade-off, this the precision needed.
// Empty for a determined parameter or without information.
std::string what_would_determine(const ParameterEstimate& p, const std::vector<TargetInformation>& targets);

struct TargetResidual {
  std::string name, experiment, field, unit;
  double measured = 0.0, sigma = 0.0, noise_sd = 0.0;
  double simulated = 0.0;      // check evaluation (DEM), linear parameters applied
  double surrogate = 0.0;      // GP mean at the optimum, linear parameters applied
  double surrogate_sd = 0.0;
  double residual = 0.0;       // (simulated - measured) / sigma
};

struct Ridge {
  bool present = false;
  std::vector<std::string> parameters;
  std::vector<double> direction;  // over all estimated parameters, scaled by their search ranges
  double condition_number = 0.0;
  double max_abs_correlation = 0.0;
  std::string breaker;  // which further target or experiment would break it
};

struct CalibrationResult {
  std::string name, simulant;
  std::vector<ParameterEstimate> parameters;  // spec order
  json held_parameters = json::array();       // the job's held parameters: {name, value, unit, why}
  int evaluations_simulated = 0, evaluations_cached = 0;
  double misfit = 0.0;            // chi^2 of the check evaluation (DEM)
  double surrogate_misfit = 0.0;  // chi^2 of the surrogate at the optimum
  double misfit_threshold = 0.0;  // chi^2 regarded as "within the measurement uncertainty"
  std::vector<TargetResidual> residuals;
  std::string stop_reason;
  std::vector<std::string> correlation_names;
  Eigen::MatrixXd correlations;
  std::string covariance_note;
  Ridge ridge;
  json check_evaluation;  // experiment id -> {result, cached}
  std::string check_failure;  // the check evaluation's failure message (its misfit is then NaN)
  json fidelity;
  int batch_size = 0;        // points per iteration the loop used (the job's, or the cores)
  std::string noise_source;  // where the noise floor came from: "replicates", "noise sites", "given"
  int probe_points = 0;      // loop points spent probing an undetermined direction (job field probe_undetermined)
  int evaluations_failed = 0;
  json failures = json::array();  // {stage, experiment, parameters, seed_offset, message} per failed run
  // Jobs with a cheap fidelity (null otherwise): each fidelity's points, the cost spent (in
  // expensive points), and per target the co-kriging's rho and the discrepancy delta at the
  // optimum (expensive = rho cheap + delta). The check evaluation runs the expensive fidelity.
  json fidelities;

  // Data for plots: the loop's points (physical values of the searched parameters), its misfit
  // history, the per-target outputs (linear parameters at their reference) and the surrogates.
  std::vector<int> searched;  // indices into parameters
  Eigen::MatrixXd points;
  Eigen::MatrixXd outputs;
  std::vector<double> misfit_history;
  std::vector<OutputSurrogate> surrogates;  // on unit-box coordinates of the searched parameters
  std::vector<double> linear_scale;         // per target: k / k0 factor applied (1 if independent)
};

// Throws ConfigError for a spec/result mismatch (e.g. a target field missing from the result:
// field "targets[i].field", naming the experiment and its numeric fields). A DEM run that fails
// (SimulationError) fails its point only: the point is recorded in `failures` and left out, and
// the job goes on; only a cancel, or a start in which fewer than two points succeed, ends it.
CalibrationResult calibrate(const JobSpec& spec, Evaluator& evaluator, const CalibrationOptions& options = {});

json to_json(const CalibrationResult& result);

// What the calibration would report at a point from DEM observations another method chose: the
// efficiency benchmark (bench/calibration_bench.sh efficiency) judges its baselines by the same
// errors as the surrogate loop. One GP per target fitted on `points` (n x searched, unit box, the
// searched parameters in spec order) and `outputs` (n x targets, linear parameters at their
// reference) with the pooled noise floor: per target the mean of the finite entries of
// `noise_variance` (n x targets; NaN where a run measured none), or the job's given noise where
// larger, as the loop pools it. Then the searched parameters at u (the method's own answer: no
// Ceres move, no DEM check) with the surrogate posterior's standard errors and the `determined`
// rule, and E[chi^2] at the truth with that floor. Throws ConfigError without searched parameters
// and std::invalid_argument for sizes that disagree or fewer than 2 points.
struct PointEstimate {
  std::vector<ParameterEstimate> parameters;  // the searched ones, spec order
  double misfit_threshold = 0.0;
  Eigen::VectorXd noise_variance;  // the pooled floor, per target
};
PointEstimate estimate_at(const JobSpec& spec, const Eigen::MatrixXd& points, const Eigen::MatrixXd& outputs,
                          const Eigen::MatrixXd& noise_variance, const Eigen::VectorXd& u);

// Physical value <-> unit-box coordinate of a parameter (linear or logarithmic).
double to_unit(const ParameterSpec& p, double value);
double from_unit(const ParameterSpec& p, double u);

}  // namespace regocal
