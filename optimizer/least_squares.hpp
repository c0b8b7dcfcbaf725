#pragma once
// Bounded nonlinear least squares with Ceres on a cheap model (the GP surrogate means), with the
// parameter covariance and a diagnosis of ridges (directions the residuals hardly constrain).
#include <Eigen/Dense>
#include <functional>
#include <string>
#include <vector>

namespace regocal {

// r(u) and, when J is not null, the Jacobian dr/du (row-major: residuals x parameters).
struct ResidualModel {
  int parameters = 0;
  int residuals = 0;
  std::function<void(const double* u, double* r, double* J)> evaluate;
};

struct LeastSquaresFit {
  Eigen::VectorXd solution;
  Eigen::VectorXd residuals;
  Eigen::MatrixXd jacobian;    // at the solution
  double cost = 0.0;           // 0.5 * sum r^2
  Eigen::MatrixXd covariance;  // (J'J)^-1 for residuals already divided by their sigma
  bool covariance_from_ceres = false;
  bool rank_deficient = false;
  std::string covariance_note;  // how the covariance was obtained, in one sentence
  std::string solver_summary;   // Ceres' one-line report
};

// Minimises 0.5 |r(u)|^2 from `start` inside [lower, upper] (Ceres trust region, dense QR).
// The covariance comes from ceres::Covariance; when J'J is rank-deficient (Ceres refuses) it is the
// Moore-Penrose pseudo-inverse of J'J and the note says so.
LeastSquaresFit fit_least_squares(const ResidualModel& model, const Eigen::VectorXd& start,
                                  const Eigen::VectorXd& lower, const Eigen::VectorXd& upper);

Eigen::MatrixXd correlation_matrix(const Eigen::MatrixXd& covariance);

struct RidgeAnalysis {
  bool present = false;
  std::vector<int> parameters;  // indices of the parameters that trade off
  Eigen::VectorXd direction;    // unit eigenvector of J'J for its smallest eigenvalue
  double condition_number = 0.0;  // largest / smallest eigenvalue of J'J (inf when singular)
  double max_abs_correlation = 0.0;
};

// J is the Jacobian with respect to scaled parameters (the unit box), so eigenvalues compare
// parameter directions on the scale of their search ranges. A ridge is reported when the
// condition number exceeds `condition_limit` or some |correlation| exceeds `correlation_limit`.
RidgeAnalysis analyse_ridge(const Eigen::MatrixXd& jacobian, const Eigen::MatrixXd& correlation,
                            double condition_limit = 1e5, double correlation_limit = 0.95);

}  // namespace regocal
