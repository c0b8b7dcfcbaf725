#pragma once
// The linear algebra and distributions behind the gap map and the attribution, on whitened
// residuals z_i = (measured_i - simulated_i) / sigma_total_i and whitened Jacobians.
#include <Eigen/Dense>

namespace regocal {

// Upper tail of the chi-square distribution, P(X > x) for `dof` degrees of freedom.
double chi2_survival(double x, double dof);
// Standard normal quantile Phi^-1(p), 0 < p < 1.
double normal_quantile(double p);

// Orthogonal projector onto the column space of J (pseudo-inverse; rank-deficient J allowed).
Eigen::MatrixXd column_projector(const Eigen::MatrixXd& J, double rcond = 1e-10);

struct ScoreTest {
  double statistic = 0.0;         // T_e = z' S (S'S)^+ S' z
  int dof = 0;                    // rank of S
  double p_value = 1.0;           // chi2 tail of T with `dof`
  double absorbed_fraction = 0.0; // kappa = 1 - |S|_F^2 / |J_e|_F^2: how much re-fitting theta absorbs
};

// Projected score test of an effect with Jacobian J_e against the base Jacobian J_theta:
// S_e = (I - P_theta) J_e. Under the base model (effect absent) T ~ chi2(rank S_e).
ScoreTest projected_score_test(const Eigen::VectorXd& z, const Eigen::MatrixXd& J_theta, const Eigen::MatrixXd& J_e);

// Largest canonical correlation between the column spaces of A and B (1 = an effect that looks
// exactly like a combination of the other on this data; 0 = orthogonal signatures).
double canonical_correlation(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B);

// G = 1 - max(chi2_eff - nu, 0) / max(chi2_base - nu, eps): 1 = the effect removes the whole excess
// misfit of the held-out targets, 0 = nothing, < 0 = worse.
double heldout_shrinkage(double chi2_effect, double chi2_base, double nu, double eps = 1e-9);

}  // namespace regocal
