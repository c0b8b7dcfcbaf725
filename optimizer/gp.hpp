#pragma once
// Gaussian-process regression: the surrogate of one DEM result field as a function of the
// calibrated parameters (Rasmussen & Williams 2006, ch. 2 and 5).
//  - Matern-5/2 kernel with one length scale per input (ARD):
//      k(r) = s2 (1 + sqrt5 r + 5 r^2 / 3) exp(-sqrt5 r),  r^2 = sum_k (x_k - x'_k)^2 / l_k^2
//  - inputs scaled to the unit box, outputs standardised (zero mean, unit variance);
//  - noise = fitted homoscedastic variance + a known per-point floor (the DEM's seed-to-seed
//    scatter), so the surrogate never interpolates noise it is told about;
//  - hyperparameters maximise the log marginal likelihood (analytic gradient, NLopt L-BFGS from
//    several seeded starts, in log-parameters); Cholesky with escalating jitter.
#include <Eigen/Dense>
#include <cstdint>
#include <string>

namespace regocal {

// In the GP's internal scales: length scales in unit-box units, variances of the standardised output.
struct GpHyperparameters {
  Eigen::VectorXd length_scales;
  double signal_variance = 1.0;
  double noise_variance = 1e-8;
};

struct GpFitOptions {
  int restarts = 4;                   // seeded random starts besides the default start
  uint64_t seed = 1;
  double min_length_scale = 0.02;     // unit-box units
  double max_length_scale = 20.0;
  double min_noise_variance = 1e-10;  // standardised units; the floor comes on top
  double max_noise_variance = 1.0;
  double min_signal_variance = 1e-2;
  double max_signal_variance = 1e2;

  // True when every field is in its range (restarts >= 0, each lower bound > 0 and at most its
  // upper bound); otherwise false with the first bad field named in *error and *field, each when
  // given. GaussianProcess::fit calls it and throws ConfigError(field, error).
  bool IsValid(std::string* error, std::string* field = nullptr) const;
};

struct GpPrediction {
  double mean = 0.0;      // output units
  double variance = 0.0;  // of the latent function (noise excluded), output units squared
};

class GaussianProcess {
 public:
  GaussianProcess() = default;
  // The box the inputs live in; every coordinate is mapped to [0, 1] by it.
  GaussianProcess(Eigen::VectorXd lower, Eigen::VectorXd upper);

  // X: n x d inputs (rows), y: n outputs, noise_floor: n known noise variances in output units
  // (empty = none). Fits the hyperparameters, then conditions on the data. Throws ConfigError when
  // the options are not IsValid().
  void fit(const Eigen::MatrixXd& X, const Eigen::VectorXd& y, const Eigen::VectorXd& noise_floor,
           const GpFitOptions& options);
  // Conditions on (new) data with the current hyperparameters kept (no refit): used for
  // "kriging believer" batches.
  void condition(const Eigen::MatrixXd& X, const Eigen::VectorXd& y, const Eigen::VectorXd& noise_floor);

  GpPrediction predict(const Eigen::VectorXd& x) const;
  // Gradient of the posterior mean with respect to x (output units per input unit).
  Eigen::VectorXd mean_gradient(const Eigen::VectorXd& x) const;

  const GpHyperparameters& hyperparameters() const { return hyper_; }
  // The prior variance of the latent function, in output units squared (signal variance x the
  // output scale^2): what predict() returns far from every data point.
  double prior_variance() const { return hyper_.signal_variance * y_sd_ * y_sd_; }
  // log p(y | X, hyperparameters) in the caller's output units (the standardisation's Jacobian,
  // -n log sd, included), so that GPs fitted on differently scaled data can be compared.
  double log_marginal_likelihood() const;
  // Length scales in the caller's input units (unit-box length times box width).
  Eigen::VectorXd input_length_scales() const;
  Eigen::Index size() const { return X_.rows(); }
  Eigen::Index dimension() const { return lower_.size(); }
  const Eigen::MatrixXd& inputs() const { return X_; }
  const Eigen::VectorXd& outputs() const { return y_raw_; }

 private:
  Eigen::VectorXd to_unit(const Eigen::VectorXd& x) const;
  void standardise(const Eigen::MatrixXd& X, const Eigen::VectorXd& y, const Eigen::VectorXd& noise_floor);
  void factorise();

  Eigen::VectorXd lower_, upper_;
  GpHyperparameters hyper_;
  Eigen::MatrixXd X_;       // raw inputs
  Eigen::MatrixXd U_;       // unit-box inputs
  Eigen::VectorXd y_raw_, floor_raw_;
  Eigen::VectorXd z_;       // standardised outputs
  Eigen::VectorXd floor_;   // standardised noise floor
  double y_mean_ = 0.0, y_sd_ = 1.0;
  Eigen::LLT<Eigen::MatrixXd> chol_;
  Eigen::VectorXd alpha_;   // K^-1 z
};

// Matern-5/2 value for a scaled distance r (signal variance 1); exposed for tests of the kernel.
double matern52(double r);

}  // namespace regocal
