#pragma once
// The calibration's posterior over the searched parameters given the surrogates: the targets'
// likelihood with each surrogate's own predictive variance in it (Kennedy & O'Hagan 2001, the
// emulator's variance added to the observation's), under a uniform prior on the unit box,
//   log p(u) = -1/2 sum_j [ (a_j m_j(u) - t_j)^2 / v_j(u) + log v_j(u) ],
//   v_j(u) = sigma_j^2 + a_j^2 (noise_j + s_j(u)^2),
// m_j, s_j the surrogate mean and sd of target j at u, a_j the profiled linear scale of its group
// (1 without one). Its mean and covariance are summed on a grid over the box and again on a grid
// over mean +- 6 sd (so a narrow posterior is resolved). Why not the Gauss-Newton (J'J)^-1 of the
// surrogate means: on noisy DEM targets the surrogate's mean follows the noise at its shortest
// length scale, and its local slope made the engine twin's errors 2-3x too small; the posterior
// reads the surrogate's values over the whole valley instead of one slope.
#include <Eigen/Dense>
#include <functional>

#include "optimizer/calibration_misfit.hpp"

namespace regocal::detail {

struct PosteriorMoments {
  Eigen::VectorXd mean;        // unit box
  Eigen::MatrixXd covariance;  // unit box
  long grid_points = 0;        // likelihood evaluations summed
};

// predict(u, mean, sd): every target's surrogate mean and sd at u (output units at the linear
// parameters' reference). d >= 1. Throws std::invalid_argument for d < 1 or sizes that disagree.
PosteriorMoments surrogate_posterior(const Misfit& misfit, const Eigen::VectorXd& sigma, const Eigen::VectorXd& noise_variance,
                                     const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&, Eigen::VectorXd&)>& predict, int d);

}  // namespace regocal::detail
