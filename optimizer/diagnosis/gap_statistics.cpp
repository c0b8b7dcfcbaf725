#include "optimizer/diagnosis/gap_statistics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace regocal {

namespace {

// Regularised lower incomplete gamma P(a, x) by its series (x < a + 1) and the upper Q(a, x) by
// Lentz's continued fraction otherwise (Abramowitz & Stegun 6.5.29 and 6.5.31).
double gamma_p_series(double a, double x) {
  double sum = 1.0 / a, term = sum;
  for (int n = 1; n < 1000; ++n) {
    term *= x / (a + n);
    sum += term;
    if (std::abs(term) < std::abs(sum) * 1e-15) break;
  }
  return sum * std::exp(-x + a * std::log(x) - std::lgamma(a));
}

double gamma_q_fraction(double a, double x) {
  const double tiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 1000; ++i) {
    double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    double delta = d * c;
    h *= delta;
    if (std::abs(delta - 1.0) < 1e-15) break;
  }
  return std::exp(-x + a * std::log(x) - std::lgamma(a)) * h;
}

}  // namespace

double chi2_survival(double x, double dof) {
  if (!(dof > 0)) throw std::invalid_argument("chi2_survival: dof must be positive");
  if (!(x > 0)) return 1.0;
  double a = 0.5 * dof, h = 0.5 * x;
  if (h < a + 1.0) return std::clamp(1.0 - gamma_p_series(a, h), 0.0, 1.0);
  return std::clamp(gamma_q_fraction(a, h), 0.0, 1.0);
}

double normal_quantile(double p) {
  if (!(p > 0.0 && p < 1.0)) throw std::invalid_argument("normal_quantile: p must lie in (0, 1)");
  // Bisection on Phi(x) = erfc(-x / sqrt 2) / 2: slow but exact to double precision.
  double lo = -40.0, hi = 40.0;
  for (int i = 0; i < 200; ++i) {
    double mid = 0.5 * (lo + hi);
    if (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

Eigen::MatrixXd column_projector(const Eigen::MatrixXd& J, double rcond) {
  const Eigen::Index n = J.rows();
  if (J.cols() == 0) return Eigen::MatrixXd::Zero(n, n);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(J, Eigen::ComputeThinU);
  const auto& s = svd.singularValues();
  double smax = s.size() ? s(0) : 0.0;
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index k = 0; k < s.size(); ++k) {
    if (s(k) > rcond * smax && s(k) > 0) P += svd.matrixU().col(k) * svd.matrixU().col(k).transpose();
  }
  return P;
}

ScoreTest projected_score_test(const Eigen::VectorXd& z, const Eigen::MatrixXd& J_theta, const Eigen::MatrixXd& J_e) {
  const Eigen::Index n = z.size();
  if (J_theta.rows() != n || J_e.rows() != n) throw std::invalid_argument("projected_score_test: row counts differ");
  Eigen::MatrixXd S = (Eigen::MatrixXd::Identity(n, n) - column_projector(J_theta)) * J_e;
  ScoreTest t;
  double je = J_e.squaredNorm();
  t.absorbed_fraction = je > 0 ? std::clamp(1.0 - S.squaredNorm() / je, 0.0, 1.0) : 1.0;
  // T = z' P_S z with P_S the projector on the columns of S; its rank is the test's dof. A column
  // left with less than 1e-6 of its norm is absorbed entirely (treated as rank loss, not as signal).
  Eigen::MatrixXd Pz = column_projector(S, 1e-6);
  t.dof = static_cast<int>(std::lround(Pz.trace()));
  if (je > 0 && S.squaredNorm() < 1e-12 * je) t.dof = 0;
  if (t.dof == 0) return t;
  t.statistic = z.dot(Pz * z);
  t.p_value = chi2_survival(t.statistic, t.dof);
  return t;
}

double canonical_correlation(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  auto basis = [](const Eigen::MatrixXd& M) {
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(M, Eigen::ComputeThinU);
    const auto& s = svd.singularValues();
    int r = 0;
    for (Eigen::Index k = 0; k < s.size(); ++k) r += s(k) > 1e-8 * std::max(s(0), 1e-300) ? 1 : 0;
    return Eigen::MatrixXd(svd.matrixU().leftCols(r));
  };
  Eigen::MatrixXd Qa = basis(A), Qb = basis(B);
  if (Qa.cols() == 0 || Qb.cols() == 0) return 0.0;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Qa.transpose() * Qb);
  return std::min(1.0, svd.singularValues()(0));
}

double heldout_shrinkage(double chi2_effect, double chi2_base, double nu, double eps) {
  return 1.0 - std::max(chi2_effect - nu, 0.0) / std::max(chi2_base - nu, eps);
}

}  // namespace regocal
