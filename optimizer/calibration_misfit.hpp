#pragma once
// The calibration's misfit: chi^2 = sum(((a_j y_j - t_j) / s_j)^2) over the targets, with every
// linear parameter (a = k / k0 of the targets that depend on it) profiled out in closed form and
// clipped to its bounds; and its expectation at the true parameters (the "converged" threshold).
#include <Eigen/Dense>
#include <vector>

#include "optimizer/job_spec.hpp"

namespace regocal::detail {

struct Misfit {
  std::vector<double> targets, sigmas;
  std::vector<int> linear_of;  // per target: index into `linear` or -1
  struct Linear {
    double lo, hi;  // bounds of k / k0
  };
  std::vector<Linear> linear;

  // The profiled k / k0 of every linear parameter for the outputs y (at k0).
  std::vector<double> scales(const Eigen::VectorXd& y) const;
  double operator()(const Eigen::VectorXd& y) const;
};

Misfit build_misfit(const JobSpec& spec);

// Targets per linear parameter: profiling k out of its n_l targets removes one degree of freedom.
std::vector<int> linear_group_sizes(const Misfit& misfit);

// E[chi^2] at the true parameters given the noise variance of every output.
double expected_misfit(const Misfit& misfit, const std::vector<int>& linear_group_size, const Eigen::VectorXd& sigma,
                       const Eigen::VectorXd& noise_variance);

}  // namespace regocal::detail
