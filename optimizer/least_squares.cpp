#include "optimizer/least_squares.hpp"

#include <ceres/ceres.h>

#include <cmath>
#include <limits>

#include "optimizer/ceres_options.hpp"

namespace regocal {

namespace {

class ModelCost final : public ceres::CostFunction {
 public:
  explicit ModelCost(const ResidualModel& m) : model_(m) {
    set_num_residuals(m.residuals);
    mutable_parameter_block_sizes()->push_back(m.parameters);
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    model_.evaluate(parameters[0], residuals, jacobians ? jacobians[0] : nullptr);
    for (int i = 0; i < model_.residuals; ++i) {
      if (!std::isfinite(residuals[i])) return false;
    }
    return true;
  }

 private:
  const ResidualModel& model_;
};

Eigen::MatrixXd pseudo_inverse(const Eigen::MatrixXd& A, bool& deficient) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::VectorXd& s = svd.singularValues();
  double tol = std::max(A.rows(), A.cols()) * (s.size() ? s(0) : 0.0) * 1e-12;
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(s.size());
  deficient = false;
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    if (s(i) > tol) inv(i) = 1.0 / s(i);
    else deficient = true;
  }
  return svd.matrixV() * inv.asDiagonal() * svd.matrixU().transpose();
}

}  // namespace

LeastSquaresFit fit_least_squares(const ResidualModel& model, const Eigen::VectorXd& start,
                                  const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  const int n = model.parameters, m = model.residuals;
  LeastSquaresFit fit;
  std::vector<double> x(start.data(), start.data() + n);
  for (int k = 0; k < n; ++k) x[static_cast<size_t>(k)] = std::min(upper(k), std::max(lower(k), x[static_cast<size_t>(k)]));
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  problem.AddResidualBlock(new ModelCost(model), nullptr, x.data());
  for (int k = 0; k < n; ++k) set_parameter_bounds(problem, x.data(), k, lower(k), upper(k));
  ceres::Solver::Options so = dense_qr_options(200, 1e-12);
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  fit.solver_summary = summary.BriefReport();
  fit.solution = Eigen::Map<Eigen::VectorXd>(x.data(), n);
  fit.residuals.resize(m);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(m, n);
  model.evaluate(x.data(), fit.residuals.data(), J.data());
  fit.jacobian = J;
  fit.cost = 0.5 * fit.residuals.squaredNorm();

  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;  // needed to detect rank deficiency reliably
  ceres::Covariance covariance(co);
  std::vector<std::pair<const double*, const double*>> blocks = {{x.data(), x.data()}};
  std::vector<double> cov(static_cast<size_t>(n) * n);
  if (covariance.Compute(blocks, &problem) && covariance.GetCovarianceBlock(x.data(), x.data(), cov.data())) {
    fit.covariance = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(cov.data(), n, n);
    fit.covariance_from_ceres = true;
    fit.covariance_note = "ceres::Covariance (dense SVD) of the surrogate residuals at the optimum";
  } else {
    bool deficient = false;
    fit.covariance = pseudo_inverse(fit.jacobian.transpose() * fit.jacobian, deficient);
    fit.rank_deficient = true;
    fit.covariance_note = "J'J is rank-deficient (ceres::Covariance refused): covariance is the pseudo-inverse of J'J, "
                          "so standard errors along the unconstrained direction are not meaningful";
  }
  return fit;
}

Eigen::MatrixXd correlation_matrix(const Eigen::MatrixXd& covariance) {
  const Eigen::Index n = covariance.rows();
  Eigen::MatrixXd c(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      double s = std::sqrt(covariance(i, i) * covariance(j, j));
      c(i, j) = i == j ? 1.0 : (s > 0.0 ? covariance(i, j) / s : 0.0);
    }
  }
  return c;
}

RidgeAnalysis analyse_ridge(const Eigen::MatrixXd& jacobian, const Eigen::MatrixXd& correlation, double condition_limit,
                            double correlation_limit) {
  RidgeAnalysis r;
  Eigen::MatrixXd jtj = jacobian.transpose() * jacobian;
  const Eigen::Index n = jtj.rows();
  if (n == 0) return r;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(jtj);
  const Eigen::VectorXd& ev = es.eigenvalues();  // ascending
  double largest = ev(n - 1), smallest = ev(0);
  r.condition_number = (largest > 0.0 && smallest > largest * 1e-15) ? largest / smallest
                                                                     : std::numeric_limits<double>::infinity();
  r.direction = es.eigenvectors().col(0);
  // Sign convention: the largest component positive, so reports are reproducible.
  Eigen::Index arg = 0;
  r.direction.cwiseAbs().maxCoeff(&arg);
  if (r.direction(arg) < 0) r.direction = -r.direction;
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = i + 1; j < n; ++j) r.max_abs_correlation = std::max(r.max_abs_correlation, std::abs(correlation(i, j)));
  }
  r.present = n > 1 && (r.condition_number > condition_limit || r.max_abs_correlation > correlation_limit);
  if (!r.present && n == 1) r.present = !(largest > 0.0);
  if (r.present) {
    double big = r.direction.cwiseAbs().maxCoeff();
    for (Eigen::Index i = 0; i < n; ++i) {
      if (std::abs(r.direction(i)) >= 0.25 * big) r.parameters.push_back(static_cast<int>(i));
    }
  }
  return r;
}

}  // namespace regocal
