#pragma once
// Bayesian optimisation of an expensive, possibly noisy forward model on the unit box:
//  1. a seeded maximin Latin hypercube of max(2d+1, 5) points;
//  2. the noise floor (seed-to-seed scatter) of every output, which enters the GP noise and the
//     stopping rule: read off the observations themselves when they carry it (an S-seed mean with
//     its seed sd, Observation::noise_variance), otherwise measured by re-evaluating the incumbent
//     with other seeds (again when the incumbent moves far and before converging at an
//     unmeasured incumbent);
//  3. per iteration: one GP per output (refitted), the misfit's expected improvement maximised by
//     NLopt (GN_DIRECT_L globally, LN_BOBYQA polish), q points per batch by the kriging believer
//     (each chosen point is added to the surrogates at its predicted mean before the next is chosen);
//  4. stop when the incumbent's misfit is within the measurement uncertainty and the surrogates are
//     confident there, when the budget is spent, or when improvement stalls;
//  5. with a determination rule (LoopProblem::determined): where step 4's misfit rule holds, or
//     improvement has stalled, but the surrogates leave a parameter undetermined, probe the
//     incumbent's least-known direction, a pair of points at +-h along it (h: its standard error,
//     0.1-0.25 of the box, longer each round), then refit and test again; up to kMaxProbeRounds
//     rounds, after which "converged" or "stalled" is declared with the parameter left
//     undetermined (the result names it). The probes measure the response along the direction the
//     standard error is made of, where the search would not look.
// A failed evaluation (Observation::failure) is recorded and counted against the budget, kept out
// of the surrogates and never requested again; the loop goes on. Only a start in which fewer than
// two points succeed ends it (SimulationError naming the first failure: the runs, not the loop,
// cannot go on).
// The incumbent is the evaluated point with the smallest misfit of the surrogate means (with noise
// the observed minimum is biased low; without noise the two agree).
#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "optimizer/acquisition.hpp"
#include "optimizer/gp.hpp"
#include "optimizer/surrogate.hpp"

namespace regocal {

// One evaluation of the forward model as the loop sees it.
struct Observation {
  Eigen::VectorXd y;  // one value per output
  // Optional, per output: the variance of y measured with the observation itself (for the mean of
  // S common seeds, seed_sd^2 / S); empty, or NaN for an output, where it was not measured.
  Eigen::VectorXd noise_variance;
  // Non-empty: the evaluation failed (e.g. a numerical blow-up that survived the retries) and y is
  // not used. The message goes into LoopResult::failures.
  std::string failure;

  Observation() = default;
  Observation(Eigen::VectorXd values) : y(std::move(values)) {}  // NOLINT: a plain value is an observation
};

// Which fidelity of the forward model a point is evaluated at.
enum class Fidelity { expensive, cheap };

// An optional cheap fidelity of the same forward model (e.g. a smaller heap). With one, the loop
// is the two-fidelity one (optimizer/multifidelity_loop.cpp): one co-kriging surrogate per output
// the cheap fidelity measures, the expensive runs spent where a cost-weighted acquisition says the
// cheap ones cannot stand in, and the incumbent always an expensive run.
struct CheapFidelity {
  // Evaluates each point at its fidelity, all in one batch (they run side by side). A cheap
  // observation's y is NaN for the outputs the cheap fidelity does not measure.
  std::function<std::vector<Observation>(const std::vector<Eigen::VectorXd>&, const std::vector<Fidelity>&)> evaluate;
  std::vector<bool> measures;  // per output: whether a cheap run measures it
  double relative_cost = 0.0;  // cost of a cheap evaluation over an expensive one, in (0, 1)
  int initial_points = 0;      // cheap start points; 0 = 2 max(2d + 1, 5)

  bool enabled() const { return static_cast<bool>(evaluate); }
};

// Whether the data determine the parameters at a point (LoopProblem::determined) and, where they
// do not, the direction of the unit box they know least (unit length; zero where no direction of
// the searched coordinates is to blame) with its standard error along it (unit-box units).
struct Determination {
  bool determined = true;
  Eigen::VectorXd direction;
  double direction_sd = 0.0;
};

struct LoopProblem {
  int dimension = 0;  // the search space is [0, 1]^dimension
  int outputs = 1;
  // Evaluates the forward model at new points (never a point requested before); one observation each.
  std::function<std::vector<Observation>(const std::vector<Eigen::VectorXd>&)> evaluate;
  // Optional: evaluates `point` again with `replicates` other random seeds.
  std::function<std::vector<Observation>(const Eigen::VectorXd& point, int replicates)> replicate;
  // Misfit of an output vector. Empty: minimise output 0 itself (closed-form EI).
  MisfitFunction misfit;
  // Measurement uncertainty of every output (the scale of "the surrogate is confident"); may be empty.
  Eigen::VectorXd output_sigma;
  // Converged when the incumbent's misfit is at most this (e.g. chi^2 <= number of targets).
  double misfit_threshold = -std::numeric_limits<double>::infinity();
  // Optional: the threshold given the noise floor in use (replaces misfit_threshold when set), so a
  // misfit that is only noise counts as converged: for chi^2, m + sum(noise_i / sigma_i^2).
  std::function<double(const Eigen::VectorXd& noise_variance)> misfit_threshold_for;
  // Optional, per output: largest noise variance at the incumbent under which "converged" may be
  // declared (where one run scatters by several sigma, a misfit under the threshold is luck).
  Eigen::VectorXd noise_limit;
  // Optional: whether the data determine the parameters at u, given the surrogates' prediction
  // there (`predict(u, mean, sd)`) and the noise floor: the caller's rule (the calibration asks for
  // every searched parameter to meet the `determined` rule of its result). Where the misfit is
  // within its threshold but this does not hold, the loop probes before it declares "converged"
  // (step 5 above): a misfit within the threshold along a direction the targets do not pin down is
  // one point of a valley, not its answer, and the misfit's expected improvement does not look
  // along the valley (measured on the engine twin: it stalled there). Empty, and in the two-fidelity
  // loop (no shipped job has a cheap fidelity yet): the misfit alone decides.
  std::function<Determination(const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&, Eigen::VectorXd&)>& predict,
                              const Eigen::VectorXd& u, const Eigen::VectorXd& noise_variance)>
      determined;
  // Optional: a cheap fidelity (then `evaluate` and `replicate` are not used: cheap.evaluate runs
  // both fidelities, and the noise floors come from the observations or the given floor).
  CheapFidelity cheap;
};

struct LoopState {
  int evaluations = 0;  // failed ones included
  int budget = 0;
  int iteration = 0;
  double best_misfit = 0.0;
};

struct LoopOptions {
  // Forward-model evaluations (points), replicates included; with a cheap fidelity, in expensive
  // evaluations (a cheap one counts its relative cost).
  int budget = 40;
  int initial_points = 0;   // 0 = max(2d + 1, 5)
  int batch_size = 1;       // q points per iteration (= parallel evaluations)
  uint64_t seed = 1;
  int stall_iterations = 8;       // stop after this many iterations without real improvement
  double stall_tolerance = 1e-3;  // relative; the misfit's noise scatter is added to it
  // Re-evaluations of the incumbent with other seeds (0 = none). Not used when the first
  // observations carry the noise of every output themselves (Observation::noise_variance).
  int noise_replicates = 0;
  // The floor is measured again (noise_replicates more evaluations) when the incumbent is farther
  // than this (unit box) from every point measured so far, and before "converged" at an unmeasured
  // incumbent; the floor in use pools all the points measured (mean of their variances).
  double noise_remeasure_distance = 0.15;
  Eigen::VectorXd noise_variance; // known noise variance per output (empty = zero)
  int mc_samples = 256;           // Monte Carlo draws for EI of a misfit
  double confidence = 0.5;        // confident when sd_i <= confidence * sqrt(sigma_i^2 + noise_i)
  GpFitOptions gp;
  // Called after every batch; returning false stops the loop ("cancelled").
  std::function<bool(const LoopState&)> progress;

  // True when every field is in its range (gp included); otherwise false, *error names the first
  // field out of range with its allowed range and value (e.g. "batch_size must be >= 1 (points
  // per iteration), got 0") and *field its name ("gp.min_length_scale" for a GP option), each when
  // given. run_bayes_loop calls it and throws ConfigError(field, error): nothing is clamped.
  bool IsValid(std::string* error, std::string* field = nullptr) const;
};

struct LoopResult {
  Eigen::MatrixXd points;       // successful evaluations x dimension (unit box)
  Eigen::MatrixXd outputs;      // successful evaluations x outputs
  Eigen::VectorXd misfits;      // observed misfit per successful evaluation
  std::vector<bool> replicate;  // true for the noise-measuring re-evaluations
  std::vector<double> best_history;  // observed misfit of the incumbent after each evaluation
  int incumbent = -1;
  std::string stop_reason;      // "converged", "budget", "stalled", "cancelled"
  // Fitted on all evaluations, one per output, predicting the expensive fidelity.
  std::vector<OutputSurrogate> surrogates;
  // The floor used: the given one, or the mean of the measured variances where larger (noise sites
  // and the observations' own, pooled).
  Eigen::VectorXd noise_variance;
  std::string noise_source;        // "given", "replicates" (observations' own) or "noise sites"
  Eigen::MatrixXd failed_points;   // failed evaluations x dimension (unit box)
  std::vector<std::string> failures;  // the message of each failed evaluation
  int iterations = 0;
  int probe_points = 0;  // points evaluated by step 5's probes (in points/outputs, not replicates)
  // Two-fidelity loops only (empty otherwise): the cheap evaluations (y NaN where not measured),
  // their noise floor per output, and the cost spent in expensive evaluations (failed ones
  // included). points/outputs/misfits above are the expensive evaluations.
  Eigen::MatrixXd cheap_points, cheap_outputs;
  Eigen::VectorXd cheap_noise_variance;
  int cheap_failed = 0;
  double cost_spent = 0.0;
};

// Throws std::invalid_argument for an inconsistent problem and ConfigError for options that are
// not IsValid().
LoopResult run_bayes_loop(const LoopProblem& problem, const LoopOptions& options);

// Refits one GP per output on the loop's data (used by the loop, and by callers that add data).
std::vector<GaussianProcess> fit_surrogates(const Eigen::MatrixXd& points, const Eigen::MatrixXd& outputs,
                                            const Eigen::VectorXd& noise_variance, const GpFitOptions& options);

}  // namespace regocal
