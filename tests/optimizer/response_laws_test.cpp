#include <catch2/catch.hpp>

#include <Eigen/Dense>

#include <cmath>
#include <random>

#include "optimizer/fit/response_laws.hpp"

using namespace regocal;

// Synthetic sweeps from the seed's own parameters plus Gaussian noise of known size: the fit must
// recover every parameter within 2 of its standard errors, and the errors must be of a sensible size.
TEST_CASE("logistic law eq 4.1 recovers the seed's parameters from noisy synthetic data", "[response_laws]") {
  const double L = 41.22, k = 6.11, mu_i = 0.12, phi0 = 1.88;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 0.8);
  std::vector<double> mu, phi;
  for (int rep = 0; rep < 3; ++rep) {
    for (double m : {0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9}) {
      mu.push_back(m);
      phi.push_back(logistic_law(m, L, k, mu_i, phi0) + noise(rng));
    }
  }
  LawFit fit = fit_logistic_law(mu, phi);
  REQUIRE(fit.converged);
  REQUIRE(fit.names.size() == 4);
  const double truth[4] = {L, k, mu_i, phi0};
  for (int i = 0; i < 4; ++i) {
    INFO(fit.names[i] << " = " << fit.values[i] << " +- " << fit.stderrs[i]);
    REQUIRE(std::isfinite(fit.stderrs[i]));
    REQUIRE(fit.stderrs[i] > 0);
    REQUIRE(std::abs(fit.values[i] - truth[i]) < 2.0 * fit.stderrs[i]);
  }
  // Noise 0.8 deg on a 41 deg rise: R^2 close to 1 and the rms residual close to the noise.
  REQUIRE(fit.r_squared > 0.99);
  REQUIRE(fit.rms_residual == Approx(0.8).margin(0.3));
  // The standard errors are those of the linearised model: s^2 (J'J)^-1 with J by central
  // differences here, independent of Ceres' covariance code.
  const int n = static_cast<int>(mu.size());
  Eigen::MatrixXd J(n, 4);
  double ssr = 0;
  for (int i = 0; i < n; ++i) {
    const double r = logistic_law(mu[i], fit.values[0], fit.values[1], fit.values[2], fit.values[3]) - phi[i];
    ssr += r * r;
    for (int q = 0; q < 4; ++q) {
      double hi[4], lo[4];
      for (int t = 0; t < 4; ++t) hi[t] = lo[t] = fit.values[t];
      const double h = 1e-6 * std::max(1.0, std::abs(fit.values[q]));
      hi[q] += h;
      lo[q] -= h;
      J(i, q) = (logistic_law(mu[i], hi[0], hi[1], hi[2], hi[3]) - logistic_law(mu[i], lo[0], lo[1], lo[2], lo[3])) / (2 * h);
    }
  }
  const Eigen::MatrixXd cov = (J.transpose() * J).inverse() * (ssr / (n - 4));
  for (int q = 0; q < 4; ++q) REQUIRE(fit.stderrs[q] == Approx(std::sqrt(cov(q, q))).epsilon(0.01));
}

TEST_CASE("linear law eq 4.2 recovers slope and intercept with standard errors", "[response_laws]") {
  const double a = 272.61, b = 30.32;  // deg per mJ/m^2, deg
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 0.5);
  std::vector<double> E, phi;
  for (int rep = 0; rep < 2; ++rep) {
    for (double e : {0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1}) {
      E.push_back(e);
      phi.push_back(a * e + b + noise(rng));
    }
  }
  LawFit fit = fit_linear_law(E, phi);
  REQUIRE(fit.converged);
  INFO("a = " << fit.values[0] << " +- " << fit.stderrs[0] << ", b = " << fit.values[1] << " +- " << fit.stderrs[1]);
  REQUIRE(std::abs(fit.values[0] - a) < 2.0 * fit.stderrs[0]);
  REQUIRE(std::abs(fit.values[1] - b) < 2.0 * fit.stderrs[1]);
  // Ordinary least squares stderr of the slope: s / sqrt(sum (x - xbar)^2) = 0.5 / sqrt(0.0165) ~ 3.9.
  REQUIRE(fit.stderrs[0] == Approx(3.9).margin(1.5));
  REQUIRE(fit.r_squared > 0.99);
}

TEST_CASE("response-law fits reject too few or bad points", "[response_laws]") {
  REQUIRE_THROWS_AS(fit_logistic_law({0.1, 0.2, 0.3, 0.4}, {1, 2, 3, 4}), std::invalid_argument);
  REQUIRE_THROWS_AS(fit_logistic_law({0.1, 0.1, 0.1, 0.2, 0.2}, {1, 2, 3, 4, 5}), std::invalid_argument);
  REQUIRE_THROWS_AS(fit_linear_law({0.1, 0.2}, {1, 2}), std::invalid_argument);
  REQUIRE_THROWS_AS(fit_linear_law({0.1, 0.2, NAN}, {1, 2, 3}), std::invalid_argument);
  REQUIRE_THROWS_AS(fit_linear_law({0.1, 0.2, 0.3}, {1, 2}), std::invalid_argument);
}
