#include <catch2/catch.hpp>

#include <cmath>

#include "optimizer/surrogate_posterior.hpp"

using namespace regocal;

namespace {
detail::Misfit two_targets(double t0, double t1, double s0, double s1) {
  detail::Misfit m;
  m.targets = {t0, t1};
  m.sigmas = {s0, s1};
  m.linear_of = {-1, -1};
  return m;
}
}  // namespace

TEST_CASE("surrogate posterior: a linear model gives the Gaussian (A' V^-1 A)^-1, the surrogate sd widens it, a ridge spreads along the box",
          "[posterior]") {
  // y = A u, targets at u* = (0.4, 0.6), sigma (1, 0.5): the posterior is N(u*, (A' S^-1 A)^-1),
  // sd ~0.025, far inside the box, so the truncation does not matter.
  Eigen::Matrix2d A;
  A << 40.0, 0.0, 8.0, 20.0;
  const Eigen::Vector2d star(0.4, 0.6), t = A * star;
  const Eigen::Vector2d sigma(1.0, 0.5);
  double surrogate_sd = 0.0;
  auto predict = [&](const Eigen::VectorXd& u, Eigen::VectorXd& mean, Eigen::VectorXd& sd) {
    mean = A * u;
    sd = Eigen::VectorXd::Constant(2, surrogate_sd);
  };
  const detail::Misfit misfit = two_targets(t(0), t(1), sigma(0), sigma(1));
  auto expected = [&](double s) {
    Eigen::Matrix2d Vinv = Eigen::Vector2d(1.0 / (sigma(0) * sigma(0) + s * s), 1.0 / (sigma(1) * sigma(1) + s * s)).asDiagonal();
    return Eigen::Matrix2d((A.transpose() * Vinv * A).inverse());
  };
  detail::PosteriorMoments p = detail::surrogate_posterior(misfit, sigma, Eigen::Vector2d::Zero(), predict, 2);
  CHECK((p.mean - star).norm() < 1e-3);
  const Eigen::Matrix2d c0 = expected(0.0);
  for (int a = 0; a < 2; ++a) {
    for (int b = 0; b < 2; ++b) CHECK(p.covariance(a, b) == Approx(c0(a, b)).epsilon(0.02).margin(1e-7));
  }
  // The surrogate's sd (and a noise floor) enter the variance of each target: sd 1 widens it.
  surrogate_sd = 1.0;
  p = detail::surrogate_posterior(misfit, sigma, Eigen::Vector2d::Zero(), predict, 2);
  const Eigen::Matrix2d c1 = expected(1.0);
  CHECK(c1(1, 1) > 2.0 * c0(1, 1));
  for (int a = 0; a < 2; ++a) CHECK(p.covariance(a, a) == Approx(c1(a, a)).epsilon(0.02));
  surrogate_sd = 0.0;
  p = detail::surrogate_posterior(misfit, sigma, Eigen::Vector2d::Ones(), predict, 2);  // noise variance 1 = sd 1
  for (int a = 0; a < 2; ++a) CHECK(p.covariance(a, a) == Approx(c1(a, a)).epsilon(0.02));

  // A ridge: one target sees only u0 + u1 = 1. The posterior is the segment u0 + u1 = 1 across
  // the box (uniform along it: sd 1/sqrt(12) = 0.29 in each coordinate), correlation -1.
  detail::Misfit ridge;
  ridge.targets = {20.0};
  ridge.sigmas = {0.1};
  ridge.linear_of = {-1};
  auto on_sum = [](const Eigen::VectorXd& u, Eigen::VectorXd& mean, Eigen::VectorXd& sd) {
    mean = Eigen::VectorXd::Constant(1, 20.0 * (u(0) + u(1)));
    sd = Eigen::VectorXd::Zero(1);
  };
  p = detail::surrogate_posterior(ridge, Eigen::VectorXd::Constant(1, 0.1), Eigen::VectorXd::Zero(1), on_sum, 2);
  CHECK(std::sqrt(p.covariance(0, 0)) == Approx(1.0 / std::sqrt(12.0)).epsilon(0.05));
  CHECK(p.covariance(0, 1) / std::sqrt(p.covariance(0, 0) * p.covariance(1, 1)) < -0.99);
  CHECK(p.mean.sum() == Approx(1.0).margin(1e-3));
  CHECK_THROWS_AS(detail::surrogate_posterior(ridge, Eigen::VectorXd::Constant(1, 0.1), Eigen::VectorXd::Zero(1), on_sum, 0),
                  std::invalid_argument);
}
