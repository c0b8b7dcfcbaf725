#pragma once
// Acquisition functions for minimising an expensive objective through GP surrogates.
#include <Eigen/Dense>
#include <cstdint>
#include <functional>

namespace regocal {

// Expected improvement below `best` of a Gaussian N(mean, sd^2) (Jones et al. 1998):
//   EI = (best - mean) Phi(u) + sd phi(u),  u = (best - mean) / sd.
double expected_improvement(double mean, double sd, double best);

// Maps the outputs of a forward model to the scalar misfit being minimised (e.g. chi^2 against
// measured targets).
using MisfitFunction = std::function<double(const Eigen::VectorXd& outputs)>;

// Expected improvement of a misfit of several independently GP-modelled outputs. The misfit is
// not Gaussian (chi^2 of Gaussians is a generalised chi^2, and a profiled linear parameter makes it
// rational), so EI is estimated by Monte Carlo: E[max(0, best - misfit(mean + sd .* z))]. The
// standard-normal draws z are fixed at construction (common random numbers), which makes the
// estimate a smooth, deterministic function of the point, as an optimiser needs.
class MonteCarloImprovement {
 public:
  MonteCarloImprovement(int outputs, int samples, uint64_t seed);
  double expected_improvement(const Eigen::VectorXd& mean, const Eigen::VectorXd& sd, double best,
                              const MisfitFunction& misfit) const;
  // Mean and standard deviation of the misfit under the same draws (for confidence checks).
  std::pair<double, double> misfit_moments(const Eigen::VectorXd& mean, const Eigen::VectorXd& sd,
                                           const MisfitFunction& misfit) const;

 private:
  Eigen::MatrixXd z_;  // samples x outputs; antithetic pairs halve the variance of the mean
};

// Lower confidence bound of chi^2 = sum(((y_i - t_i)/s_i)^2) with y_i ~ N(m_i, v_i), from its
// exact first two moments: E = sum((d_i^2 + v_i)/s_i^2), Var = sum((2 v_i^2 + 4 v_i d_i^2)/s_i^4),
// d_i = m_i - t_i.  LCB = E - kappa sqrt(Var). Offered as the cheap alternative to EI.
double chi2_lower_confidence_bound(const Eigen::VectorXd& mean, const Eigen::VectorXd& variance,
                                   const Eigen::VectorXd& targets, const Eigen::VectorXd& sigmas, double kappa);

}  // namespace regocal
