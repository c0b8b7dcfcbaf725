#pragma once
// A two-fidelity surrogate of one output: the autoregressive model of Kennedy & O'Hagan (2000),
//
//     f_expensive(x) = rho * f_cheap(x) + delta(x),
//
// with f_cheap and the discrepancy delta independent Gaussian processes, fitted in the recursive
// way of Le Gratiet & Garnier (2014): the cheap GP on the cheap runs alone; then rho and the delta
// GP on the expensive runs, with the cheap GP's mean in place of f_cheap at those points. The
// designs need not be nested: delta is fitted to y_e - rho m_cheap(x_e) with the expensive runs'
// own noise, so it absorbs the cheap mean's error at the expensive points with the discrepancy.
//
// rho maximises the marginal likelihood of the delta GP (in output units, so values of rho are
// compared on one scale): a grid over [rho_min, rho_max], then a golden-section refinement around
// the best grid value. Prediction of the expensive fidelity:
//     mean = rho m_cheap(x) + m_delta(x),
//     variance = rho^2 v_cheap(x) (v_delta(x) / s_delta^2) + v_delta(x),
// s_delta^2 the delta GP's prior variance. The factor v_delta / s_delta^2 (1 far from every
// expensive run, ~0 at one) is there because delta was fitted to what the cheap mean got wrong at
// the expensive runs: near one, the error of m_cheap and that of m_delta cancel (the sum
// reproduces the run), so the cheap part's variance no longer adds in full. Without it the
// prediction at an expensive run never became more certain than rho^2 x the cheap surrogate's
// variance there, and a loop on noisy cheap runs could not be confident at any point (measured on
// the two-fidelity engine twin: docs/calibration.md).
// Use: a cheap DEM fidelity (a small heap) teaches the shape of the response; a few expensive runs
// (the standard heap) correct its level and tilt. rho near 1 and a small delta mean the cheap
// fidelity is a good stand-in; a large delta says where it is not.
#include <Eigen/Dense>
#include <string>

#include "optimizer/gp.hpp"

namespace regocal {

struct CoKrigingOptions {
  double rho_min = -1.0;  // search range of rho (1: output units of the expensive per cheap unit)
  double rho_max = 3.0;
  int rho_grid = 41;      // grid values, ends included, before the golden-section refinement
  GpFitOptions gp;        // for both GPs (the delta GP's seed is gp.seed + 1)

  // True when rho_min < rho_max (both finite), rho_grid >= 3 and gp is valid; otherwise false with
  // the first bad field in *error and *field. CoKriging::fit throws ConfigError(field, error).
  bool IsValid(std::string* error, std::string* field = nullptr) const;
};

class CoKriging {
 public:
  CoKriging() = default;
  // The box both fidelities' inputs live in (as GaussianProcess).
  CoKriging(Eigen::VectorXd lower, Eigen::VectorXd upper);

  // Cheap runs (Xc, yc, their noise variances, may be empty) and expensive runs (Xe, ye, noise).
  // Needs at least 2 runs of each fidelity.
  void fit(const Eigen::MatrixXd& Xc, const Eigen::VectorXd& yc, const Eigen::VectorXd& noise_cheap, const Eigen::MatrixXd& Xe,
           const Eigen::VectorXd& ye, const Eigen::VectorXd& noise_expensive, const CoKrigingOptions& options);

  // Conditions on (new) data with rho and both GPs' hyperparameters kept (no refit): used for
  // "kriging believer" batches, as GaussianProcess::condition.
  void condition(const Eigen::MatrixXd& Xc, const Eigen::VectorXd& yc, const Eigen::VectorXd& noise_cheap, const Eigen::MatrixXd& Xe,
                 const Eigen::VectorXd& ye, const Eigen::VectorXd& noise_expensive);

  GpPrediction predict(const Eigen::VectorXd& x) const;        // the expensive fidelity
  GpPrediction predict_cheap(const Eigen::VectorXd& x) const;  // the cheap one
  GpPrediction predict_delta(const Eigen::VectorXd& x) const;  // the discrepancy alone
  // Gradient of the expensive fidelity's mean: rho grad m_cheap + grad m_delta.
  Eigen::VectorXd mean_gradient(const Eigen::VectorXd& x) const;

  double rho() const { return rho_; }
  const GaussianProcess& cheap() const { return cheap_; }
  const GaussianProcess& delta() const { return delta_; }

 private:
  // The delta GP's data at a given rho, and its log marginal likelihood after fitting.
  double fit_delta(double rho, const CoKrigingOptions& options);
  // Keeps the expensive runs and the cheap GP's posterior at them (mean, variance).
  void set_expensive(const Eigen::MatrixXd& Xe, const Eigen::VectorXd& ye, const Eigen::VectorXd& noise_expensive);
  // The delta GP's data at rho_: the expensive runs less rho x the cheap mean, with the expensive
  // runs' own noise (the cheap mean's error there is part of what delta absorbs; see predict).
  Eigen::VectorXd delta_data() const { return ye_ - rho_ * cheap_mean_e_; }
  const Eigen::VectorXd& delta_noise() const { return noise_e_; }

  Eigen::VectorXd lower_, upper_;
  GaussianProcess cheap_, delta_;
  double rho_ = 1.0;
  Eigen::MatrixXd Xe_;
  Eigen::VectorXd ye_, noise_e_;   // expensive runs and their own noise
  Eigen::VectorXd cheap_mean_e_;   // cheap GP mean at the expensive points
  Eigen::VectorXd cheap_var_e_;    // and its variance there
};

}  // namespace regocal
