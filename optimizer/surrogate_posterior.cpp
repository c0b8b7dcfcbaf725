#include "optimizer/surrogate_posterior.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace regocal::detail {

namespace {

// Grid points per coordinate: ~20,000 likelihood evaluations per pass (141 per coordinate in 2-D,
// 27 in 3-D), at least 5.
int points_per_coordinate(int d) {
  const int g = static_cast<int>(std::floor(std::pow(20000.0, 1.0 / d)));
  return std::clamp(g, 5, 201);
}

double log_likelihood(const Misfit& misfit, const Eigen::VectorXd& sigma, const Eigen::VectorXd& noise, const Eigen::VectorXd& mean,
                      const Eigen::VectorXd& sd) {
  const std::vector<double> alpha = misfit.scales(mean);
  double ll = 0.0;
  for (Eigen::Index j = 0; j < mean.size(); ++j) {
    const int l = misfit.linear_of[static_cast<size_t>(j)];
    const double a = l >= 0 ? alpha[static_cast<size_t>(l)] : 1.0;
    const double v = sigma(j) * sigma(j) + a * a * (noise(j) + sd(j) * sd(j));
    const double r = a * mean(j) - misfit.targets[static_cast<size_t>(j)];
    ll -= 0.5 * (r * r / v + std::log(v));
  }
  return ll;
}

// Moments of the likelihood on the cell centres of a G^d grid over [lo, hi].
PosteriorMoments grid_moments(const Misfit& misfit, const Eigen::VectorXd& sigma, const Eigen::VectorXd& noise,
                              const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&, Eigen::VectorXd&)>& predict,
                              const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  const int d = static_cast<int>(lo.size()), g = points_per_coordinate(d);
  long total = 1;
  for (int k = 0; k < d; ++k) total *= g;
  std::vector<Eigen::VectorXd> points(static_cast<size_t>(total));
  std::vector<double> ll(static_cast<size_t>(total));
  Eigen::VectorXd mean, sd;
  double best = -std::numeric_limits<double>::infinity();
  for (long i = 0; i < total; ++i) {
    Eigen::VectorXd u(d);
    long rest = i;
    for (int k = 0; k < d; ++k) {
      u(k) = lo(k) + (hi(k) - lo(k)) * ((rest % g) + 0.5) / g;
      rest /= g;
    }
    predict(u, mean, sd);
    ll[static_cast<size_t>(i)] = log_likelihood(misfit, sigma, noise, mean, sd);
    best = std::max(best, ll[static_cast<size_t>(i)]);
    points[static_cast<size_t>(i)] = std::move(u);
  }
  PosteriorMoments out;
  out.grid_points = total;
  out.mean = Eigen::VectorXd::Zero(d);
  out.covariance = Eigen::MatrixXd::Zero(d, d);
  double weight = 0.0;
  for (long i = 0; i < total; ++i) {
    const double w = std::exp(ll[static_cast<size_t>(i)] - best);
    weight += w;
    out.mean += w * points[static_cast<size_t>(i)];
  }
  out.mean /= weight;
  for (long i = 0; i < total; ++i) {
    const double w = std::exp(ll[static_cast<size_t>(i)] - best);
    const Eigen::VectorXd e = points[static_cast<size_t>(i)] - out.mean;
    out.covariance += w * e * e.transpose();
  }
  out.covariance /= weight;
  // A grid resolves a posterior no narrower than its cells: add their own variance (h^2 / 12)
  // only where the summed one is below it, so a posterior inside one cell reads as one cell.
  for (int k = 0; k < d; ++k) {
    const double h = (hi(k) - lo(k)) / g;
    out.covariance(k, k) = std::max(out.covariance(k, k), h * h / 12.0);
  }
  return out;
}

}  // namespace

PosteriorMoments surrogate_posterior(const Misfit& misfit, const Eigen::VectorXd& sigma, const Eigen::VectorXd& noise_variance,
                                     const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&, Eigen::VectorXd&)>& predict, int d) {
  if (d < 1) throw std::invalid_argument("surrogate_posterior: need at least one searched parameter");
  if (sigma.size() != static_cast<Eigen::Index>(misfit.targets.size()) || noise_variance.size() != sigma.size()) {
    throw std::invalid_argument("surrogate_posterior: sigma and noise_variance need one entry per target");
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(d), one = Eigen::VectorXd::Ones(d);
  PosteriorMoments coarse = grid_moments(misfit, sigma, noise_variance, predict, zero, one);
  // The second grid over mean +- 6 sd (within the box): where the first pass found a narrow
  // posterior it is resolved; where it found a wide one the box is (nearly) the same.
  Eigen::VectorXd lo(d), hi(d);
  for (int k = 0; k < d; ++k) {
    const double s = std::sqrt(coarse.covariance(k, k));
    lo(k) = std::max(0.0, coarse.mean(k) - 6.0 * s);
    hi(k) = std::min(1.0, coarse.mean(k) + 6.0 * s);
  }
  PosteriorMoments fine = grid_moments(misfit, sigma, noise_variance, predict, lo, hi);
  fine.grid_points += coarse.grid_points;
  return fine;
}

}  // namespace regocal::detail
