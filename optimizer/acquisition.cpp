#include "optimizer/acquisition.hpp"

#include <cmath>

#include "optimizer/random.hpp"

namespace regocal {

double expected_improvement(double mean, double sd, double best) {
  double gain = best - mean;
  if (!(sd > 1e-300)) return std::max(0.0, gain);
  double u = gain / sd;
  double Phi = 0.5 * std::erfc(-u / std::sqrt(2.0));
  double phi = std::exp(-0.5 * u * u) / std::sqrt(2.0 * M_PI);
  return std::max(0.0, gain * Phi + sd * phi);
}

MonteCarloImprovement::MonteCarloImprovement(int outputs, int samples, uint64_t seed) {
  int half = std::max(1, samples / 2);
  z_.resize(2 * half, outputs);
  SeededRandom rng(seed);
  for (int s = 0; s < half; ++s) {
    for (int i = 0; i < outputs; ++i) {
      double v = rng.normal();
      z_(2 * s, i) = v;
      z_(2 * s + 1, i) = -v;
    }
  }
}

double MonteCarloImprovement::expected_improvement(const Eigen::VectorXd& mean, const Eigen::VectorXd& sd,
                                                   double best, const MisfitFunction& misfit) const {
  double sum = 0.0;
  Eigen::VectorXd y(mean.size());
  for (Eigen::Index s = 0; s < z_.rows(); ++s) {
    y = mean + (sd.array() * z_.row(s).transpose().array()).matrix();
    sum += std::max(0.0, best - misfit(y));
  }
  return sum / static_cast<double>(z_.rows());
}

std::pair<double, double> MonteCarloImprovement::misfit_moments(const Eigen::VectorXd& mean, const Eigen::VectorXd& sd,
                                                                const MisfitFunction& misfit) const {
  double s1 = 0.0, s2 = 0.0;
  Eigen::VectorXd y(mean.size());
  for (Eigen::Index s = 0; s < z_.rows(); ++s) {
    y = mean + (sd.array() * z_.row(s).transpose().array()).matrix();
    double m = misfit(y);
    s1 += m;
    s2 += m * m;
  }
  double n = static_cast<double>(z_.rows());
  double mu = s1 / n;
  return {mu, std::sqrt(std::max(0.0, s2 / n - mu * mu))};
}

double chi2_lower_confidence_bound(const Eigen::VectorXd& mean, const Eigen::VectorXd& variance,
                                   const Eigen::VectorXd& targets, const Eigen::VectorXd& sigmas, double kappa) {
  double e = 0.0, var = 0.0;
  for (Eigen::Index i = 0; i < mean.size(); ++i) {
    double d = mean(i) - targets(i), s2 = sigmas(i) * sigmas(i), v = variance(i);
    e += (d * d + v) / s2;
    var += (2.0 * v * v + 4.0 * v * d * d) / (s2 * s2);
  }
  return e - kappa * std::sqrt(var);
}

}  // namespace regocal
