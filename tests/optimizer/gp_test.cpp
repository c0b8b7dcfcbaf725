#include <catch2/catch.hpp>

#include <cmath>

#include "optimizer/design.hpp"
#include "optimizer/gp.hpp"
#include "optimizer/random.hpp"

using namespace regocal;

namespace {
double smooth2(const Eigen::VectorXd& x) { return std::sin(3.0 * x(0)) + 0.5 * x(1) * x(1) - 0.3 * x(0) * x(1); }
}  // namespace

TEST_CASE("GP interpolates noise-free data and is certain only there", "[gp]") {
  Eigen::VectorXd lo(2), hi(2);
  lo << -1.0, 0.0;
  hi << 2.0, 3.0;
  Eigen::MatrixXd U = latin_hypercube(15, 2, 7);
  Eigen::MatrixXd X(15, 2);
  Eigen::VectorXd y(15);
  for (int i = 0; i < 15; ++i) {
    X.row(i) = (lo.array() + U.row(i).transpose().array() * (hi - lo).array()).matrix().transpose();
    y(i) = smooth2(X.row(i).transpose());
  }
  GaussianProcess gp(lo, hi);
  gp.fit(X, y, Eigen::VectorXd(), GpFitOptions{});
  double max_error = 0.0, max_sd = 0.0;
  for (int i = 0; i < 15; ++i) {
    auto p = gp.predict(X.row(i).transpose());
    max_error = std::max(max_error, std::abs(p.mean - y(i)));
    max_sd = std::max(max_sd, std::sqrt(p.variance));
  }
  CHECK(max_error < 1e-6);
  CHECK(max_sd < 1e-3);
  // Away from the data the variance grows: halfway between a point and its neighbourhood, and far out.
  Eigen::VectorXd x0 = X.row(0).transpose();
  Eigen::VectorXd step = Eigen::VectorXd::Constant(2, 0.05);
  double sd_near = std::sqrt(gp.predict(x0 + step).variance);
  double sd_far = std::sqrt(gp.predict(hi + Eigen::VectorXd::Constant(2, 1.0)).variance);
  CHECK(sd_near > 10.0 * max_sd);
  CHECK(sd_far > sd_near);

  // The analytic mean gradient matches central differences.
  Eigen::VectorXd xm(2);
  xm << 0.4, 1.3;
  Eigen::VectorXd g = gp.mean_gradient(xm);
  for (int k = 0; k < 2; ++k) {
    Eigen::VectorXd e = Eigen::VectorXd::Zero(2);
    e(k) = 1e-5;
    double fd = (gp.predict(xm + e).mean - gp.predict(xm - e).mean) / 2e-5;
    CHECK(g(k) == Approx(fd).epsilon(1e-5).margin(1e-7));
  }
}

TEST_CASE("GP recovers the length scales of samples drawn from a known GP", "[gp]") {
  // Draw one realisation of a zero-mean Matern-5/2 GP with ARD length scales (0.15, 0.45) on
  // 120 points of the unit square (plus 1e-4 noise), fit, compare.
  const int n = 120;
  Eigen::MatrixXd X = latin_hypercube(n, 2, 11, 5);
  const double l0 = 0.15, l1 = 0.45, noise = 1e-4;
  Eigen::MatrixXd K(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      double a = (X(i, 0) - X(j, 0)) / l0, b = (X(i, 1) - X(j, 1)) / l1;
      K(i, j) = 2.0 * matern52(std::sqrt(a * a + b * b)) + (i == j ? noise : 0.0);
    }
  }
  Eigen::MatrixXd L = K.llt().matrixL();
  SeededRandom rng(3);
  Eigen::VectorXd w(n);
  for (int i = 0; i < n; ++i) w(i) = rng.normal();
  Eigen::VectorXd y = L * w;
  GaussianProcess gp(Eigen::VectorXd::Zero(2), Eigen::VectorXd::Ones(2));
  GpFitOptions o;
  o.restarts = 3;
  gp.fit(X, y, Eigen::VectorXd(), o);
  Eigen::VectorXd l = gp.input_length_scales();
  INFO("fitted length scales " << l.transpose());
  CHECK(l(0) == Approx(l0).epsilon(0.30));
  CHECK(l(1) == Approx(l1).epsilon(0.30));
}

TEST_CASE("GP noise floor keeps the surrogate from interpolating noise", "[gp]") {
  Eigen::VectorXd lo = Eigen::VectorXd::Zero(1), hi = Eigen::VectorXd::Ones(1);
  const int n = 30;
  Eigen::MatrixXd X(n, 1);
  Eigen::VectorXd y(n);
  SeededRandom rng(5);
  for (int i = 0; i < n; ++i) {
    X(i, 0) = (i + 0.5) / n;
    y(i) = 2.0 * X(i, 0) + 0.1 * rng.normal();
  }
  GaussianProcess gp(lo, hi);
  gp.fit(X, y, Eigen::VectorXd::Constant(n, 0.01), GpFitOptions{});
  // The mean follows the line (residual rms well below the 0.1 noise) instead of the noisy points.
  double rms_line = 0.0;
  for (int i = 0; i < n; ++i) rms_line += std::pow(gp.predict(X.row(i).transpose()).mean - 2.0 * X(i, 0), 2);
  rms_line = std::sqrt(rms_line / n);
  CHECK(rms_line < 0.05);
}
