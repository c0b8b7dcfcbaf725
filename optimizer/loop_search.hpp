#pragma once
// The acquisition search shared by the single- and two-fidelity loops (optimizer/bayes_loop.cpp,
// optimizer/multifidelity_loop.cpp): expected improvement of the misfit under a predictor of every
// output, maximised over the unit box, and the exploration point for when EI offers nothing.
// Internal to the optimizer room (namespace detail); callers use run_bayes_loop.
#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "optimizer/bayes_loop.hpp"
#include "optimizer/random.hpp"

namespace regocal::detail {

// Two points closer than this (unit box) count as the same request: the model would learn nothing.
inline constexpr double kMinSeparation = 1e-6;

// EI below this fraction of the incumbent's misfit (at least of 1) counts as nothing to offer.
inline constexpr double kNegligibleImprovement = 1e-12;

// The space-filling start has max(2d + 1, 5) points: 2d + 1 resolves a slope and a curvature per
// coordinate; 5 keeps a one- or two-parameter GP from being fitted on 3 points.
inline constexpr int kInitialPointsPerDimension = 2, kMinInitialPoints = 5;
inline int default_initial_points(int d) { return d * kInitialPointsPerDimension + 1 > kMinInitialPoints ? d * kInitialPointsPerDimension + 1 : kMinInitialPoints; }

// Seed salts: every random stream of a loop derives from options.seed (and gp.seed), so a run is
// reproducible; the salts keep the streams apart. The Latin hypercube uses the seed itself.
//  - exploration candidates: XOR with 2^64 / golden ratio (the splitmix64 increment), which flips
//    about half the bits, so the stream does not start in step with the design's;
//  - Monte Carlo draws of EI: seed + 17, any fixed offset off the design's seed;
//  - GP restarts: + 7919 (the 1000th prime) per output and + 104729 (the 10000th prime) per
//    iteration, so no two GPs of one run draw the same restart points.
inline constexpr uint64_t kExplorationSeedSalt = 0x9e3779b97f4a7c15ULL;
inline constexpr uint64_t kMonteCarloSeedOffset = 17;
inline constexpr uint64_t kOutputSeedStride = 7919;
inline constexpr uint64_t kIterationSeedStride = 104729;

// Mean and sd of every output at a unit-box point (the surrogates' prediction of the fidelity the
// misfit is about).
using Predictor = std::function<void(const Eigen::VectorXd& u, Eigen::VectorXd& mean, Eigen::VectorXd& sd)>;

double misfit_of(const LoopProblem& problem, const Eigen::VectorXd& y);

double distance_to(const std::vector<Eigen::VectorXd>& points, const Eigen::VectorXd& u);

Eigen::MatrixXd rows(const std::vector<Eigen::VectorXd>& v, Eigen::Index cols);

// The expected improvement of the misfit below `best` at u (closed form for one output without a
// misfit function, Monte Carlo otherwise).
double expected_improvement_at(const LoopProblem& problem, const Predictor& predict, const MonteCarloImprovement& mc, double best,
                               const Eigen::VectorXd& u);

// Maximises the expected improvement over the unit box: DIRECT-L for the global picture, then
// BOBYQA from DIRECT's best point and from the incumbent. Returns the best point and its value.
std::pair<Eigen::VectorXd, double> maximise_expected_improvement(const LoopProblem& problem, const Predictor& predict,
                                                                 const MonteCarloImprovement& mc, double best,
                                                                 const Eigen::VectorXd& incumbent);

// The noise floor per output: the mean of the finite variances over `sets` (summed in order), or
// `given` where that is larger or none is finite. `contributed`, when given, receives per set
// whether any of its variances counted.
Eigen::VectorXd pooled_variance(const std::vector<const std::vector<Eigen::VectorXd>*>& sets, const Eigen::VectorXd& given,
                                std::vector<bool>* contributed = nullptr);

// "Converged" at the incumbent: its observed misfit within the threshold for this noise floor, the
// floor within problem.noise_limit (where one run scatters by several sigma, a match is luck), and
// the surrogates confident there (sd_i <= confidence sqrt(sigma_i^2 + noise_i) for every output).
bool confident_converged(const LoopProblem& problem, const LoopOptions& options, const Eigen::VectorXd& noise_variance,
                         double incumbent_misfit, const Eigen::VectorXd& sd_at_incumbent);

// Pure exploration when EI has nothing to offer or repeats a point: among seeded random candidates,
// the one where the surrogates are least certain (sum of sd / sigma), away from every known point.
Eigen::VectorXd exploration_point(const LoopProblem& problem, const Predictor& predict, const std::vector<Eigen::VectorXd>& known,
                                  SeededRandom& rng);

}  // namespace regocal::detail
