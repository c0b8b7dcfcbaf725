// The two-fidelity surrogate (optimizer/cokriging.hpp) on the test function of Forrester, Sobester
// & Keane (2007, Proc. R. Soc. A 463; "Engineering design via surrogate modelling", 2008, sec. 8.5):
//   expensive f_e(x) = (6x - 2)^2 sin(12x - 4),   cheap f_c(x) = 0.5 f_e(x) + 10 (x - 0.5) + 5,
// so f_e = 2 f_c - 20 x exactly: rho = 2 and delta(x) = -20 x, a known bias between fidelities.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/core/errors.hpp"
#include "optimizer/cokriging.hpp"

using namespace regocal;

namespace {

double forrester(double x) { return std::pow(6.0 * x - 2.0, 2) * std::sin(12.0 * x - 4.0); }
double forrester_cheap(double x) { return 0.5 * forrester(x) + 10.0 * (x - 0.5) + 5.0; }

Eigen::MatrixXd column(std::initializer_list<double> v) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(v.size()), 1);
  Eigen::Index i = 0;
  for (double x : v) m(i++, 0) = x;
  return m;
}

Eigen::VectorXd apply(double (*f)(double), const Eigen::MatrixXd& X) {
  Eigen::VectorXd y(X.rows());
  for (Eigen::Index i = 0; i < X.rows(); ++i) y(i) = f(X(i, 0));
  return y;
}

// RMS error of `predict` against f_e on 101 points of [0, 1].
template <typename Surrogate>
double rms_error(const Surrogate& s) {
  double sum = 0.0;
  for (int i = 0; i <= 100; ++i) {
    const double x = i / 100.0;
    sum += std::pow(s.predict(Eigen::VectorXd::Constant(1, x)).mean - forrester(x), 2);
  }
  return std::sqrt(sum / 101.0);
}

}  // namespace

TEST_CASE("co-kriging recovers rho = 2 and the discrepancy -20x of the Forrester pair", "[cokriging]") {
  // Forrester's design: 11 cheap runs, 4 expensive ones (not nested in general; here they are).
  const Eigen::MatrixXd Xc = column({0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0});
  const Eigen::MatrixXd Xe = column({0.0, 0.4, 0.6, 1.0});
  CoKriging ck(Eigen::VectorXd::Zero(1), Eigen::VectorXd::Ones(1));
  CoKrigingOptions o;
  ck.fit(Xc, apply(forrester_cheap, Xc), Eigen::VectorXd(), Xe, apply(forrester, Xe), Eigen::VectorXd(), o);
  INFO("rho " << ck.rho());
  CHECK(ck.rho() == Approx(2.0).margin(0.15));
  // The discrepancy is the line -20 x between the expensive points.
  for (double x : {0.2, 0.5, 0.8}) CHECK(ck.predict_delta(Eigen::VectorXd::Constant(1, x)).mean == Approx(-20.0 * x).margin(2.0));
  // The two-fidelity surrogate knows f_e far better than a GP on the 4 expensive runs alone.
  GaussianProcess expensive_only(Eigen::VectorXd::Zero(1), Eigen::VectorXd::Ones(1));
  expensive_only.fit(Xe, apply(forrester, Xe), Eigen::VectorXd(), o.gp);
  const double e_ck = rms_error(ck), e_gp = rms_error(expensive_only);
  WARN("Forrester: rho " << ck.rho() << ", RMS error co-kriging " << e_ck << ", expensive-only GP " << e_gp);
  CHECK(e_ck < 0.1 * e_gp);
  CHECK(e_ck < 0.5);  // the range of f_e is about -6 to 16
  // Its minimum is Forrester's, x = 0.7572 (f_e = -6.0207).
  double best_x = 0.0, best = 1e9;
  for (int i = 0; i <= 1000; ++i) {
    const double v = ck.predict(Eigen::VectorXd::Constant(1, i / 1000.0)).mean;
    if (v < best) best = v, best_x = i / 1000.0;
  }
  CHECK(best_x == Approx(0.7572).margin(0.01));
  CHECK(best == Approx(-6.0207).margin(0.3));
  // At an expensive run (noise-free) the prediction is the run itself, with ~zero variance.
  const GpPrediction at = ck.predict(Eigen::VectorXd::Constant(1, 0.6));
  CHECK(at.mean == Approx(forrester(0.6)).margin(0.05));
  CHECK(at.variance < 1e-3);
}

TEST_CASE("co-kriging of a cheap fidelity offset by a constant: rho 1, delta the offset", "[cokriging]") {
  // The DEM case: the quick heap reads a few degrees steeper than the standard one everywhere.
  const Eigen::MatrixXd Xc = column({0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0});
  const Eigen::MatrixXd Xe = column({0.1, 0.5, 0.9});
  Eigen::VectorXd yc = apply(forrester, Xc).array() + 3.0;
  CoKriging ck(Eigen::VectorXd::Zero(1), Eigen::VectorXd::Ones(1));
  ck.fit(Xc, yc, Eigen::VectorXd(), Xe, apply(forrester, Xe), Eigen::VectorXd(), CoKrigingOptions{});
  CHECK(ck.rho() == Approx(1.0).margin(0.1));
  for (double x : {0.3, 0.7}) CHECK(ck.predict_delta(Eigen::VectorXd::Constant(1, x)).mean == Approx(-3.0).margin(0.5));
  CHECK(rms_error(ck) < 0.5);
}

TEST_CASE("co-kriging options name the bad field", "[cokriging][options]") {
  std::string error, field;
  CoKrigingOptions o;
  CHECK(o.IsValid(&error, &field));
  o.rho_max = o.rho_min;
  CHECK_FALSE(o.IsValid(&error, &field));
  CHECK(field == "rho_max");
  o = CoKrigingOptions{};
  o.rho_grid = 2;
  CHECK_FALSE(o.IsValid(&error, &field));
  CHECK(field == "rho_grid");
  CoKriging ck(Eigen::VectorXd::Zero(1), Eigen::VectorXd::Ones(1));
  CHECK_THROWS_AS(ck.fit(column({0.0, 1.0}), Eigen::VectorXd::Zero(2), {}, column({0.5, 0.6}), Eigen::VectorXd::Zero(2), {}, o), ConfigError);
}

TEST_CASE("GP log marginal likelihood is in output units: scaling y by 10 lowers it by n ln 10", "[gp]") {
  const Eigen::MatrixXd X = column({0.0, 0.15, 0.3, 0.5, 0.7, 0.9});
  Eigen::VectorXd y = apply(forrester, X);
  GaussianProcess a(Eigen::VectorXd::Zero(1), Eigen::VectorXd::Ones(1)), b = a;
  GpFitOptions o;
  a.fit(X, y, Eigen::VectorXd(), o);
  b.fit(X, 10.0 * y, Eigen::VectorXd(), o);
  CHECK(b.log_marginal_likelihood() == Approx(a.log_marginal_likelihood() - 6.0 * std::log(10.0)).epsilon(1e-6));
  // Against the formula with the fitted hyperparameters: -z'K^-1 z / 2 - ln|K| / 2 - n ln(2 pi) / 2 - n ln sd.
  const GpHyperparameters& h = a.hyperparameters();
  const double mean = y.mean(), sd = std::sqrt((y.array() - mean).square().sum() / 5.0);
  const Eigen::VectorXd z = (y.array() - mean) / sd;
  Eigen::MatrixXd K(6, 6);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) K(i, j) = h.signal_variance * matern52(std::abs(X(i, 0) - X(j, 0)) / h.length_scales(0)) + (i == j ? h.noise_variance : 0.0);
  Eigen::LLT<Eigen::MatrixXd> llt(K);
  const double logdet = 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
  const double expected = -0.5 * z.dot(llt.solve(z)) - 0.5 * logdet - 3.0 * std::log(2.0 * M_PI) - 6.0 * std::log(sd);
  CHECK(a.log_marginal_likelihood() == Approx(expected).epsilon(1e-6));
}
