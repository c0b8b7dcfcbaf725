#include "optimizer/cokriging.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "engine/core/errors.hpp"
#include "optimizer/option_check.hpp"

namespace regocal {

namespace {

// Golden-section steps after the grid: each shrinks the bracket (two grid cells) by 0.618, so 30
// steps resolve rho to ~1e-6 of the range, far below its statistical error.
constexpr int kGoldenSteps = 30;
const double kInverseGolden = (std::sqrt(5.0) - 1.0) / 2.0;

}  // namespace

bool CoKrigingOptions::IsValid(std::string* error, std::string* field) const {
  OptionCheck check;
  check.require(std::isfinite(rho_min), "rho_min", "a finite number", rho_min);
  check.require(std::isfinite(rho_max) && rho_max > rho_min, "rho_max", "finite and > rho_min", rho_max);
  check.require(rho_grid >= 3, "rho_grid", ">= 3 (grid values of rho, ends included)", rho_grid);
  std::string gp_error, gp_field;
  if (!gp.IsValid(&gp_error, &gp_field)) check.fail("gp." + gp_field, "gp." + gp_error);
  return check.passed(error, field);
}

CoKriging::CoKriging(Eigen::VectorXd lower, Eigen::VectorXd upper)
    : lower_(std::move(lower)), upper_(std::move(upper)), cheap_(lower_, upper_), delta_(lower_, upper_) {}

double CoKriging::fit_delta(double rho, const CoKrigingOptions& options) {
  rho_ = rho;
  GpFitOptions o = options.gp;
  o.seed = options.gp.seed + 1;
  delta_ = GaussianProcess(lower_, upper_);
  delta_.fit(Xe_, delta_data(), delta_noise(), o);
  return delta_.log_marginal_likelihood();
}

void CoKriging::set_expensive(const Eigen::MatrixXd& Xe, const Eigen::VectorXd& ye, const Eigen::VectorXd& noise_expensive) {
  if (ye.size() != Xe.rows() || (noise_expensive.size() != 0 && noise_expensive.size() != ye.size())) {
    throw std::invalid_argument("CoKriging: expensive inputs, outputs and noise must match");
  }
  Xe_ = Xe;
  ye_ = ye;
  noise_e_ = noise_expensive.size() ? noise_expensive : Eigen::VectorXd::Zero(ye.size());
  cheap_mean_e_.resize(ye.size());
  cheap_var_e_.resize(ye.size());
  for (Eigen::Index i = 0; i < Xe.rows(); ++i) {
    const GpPrediction p = cheap_.predict(Xe.row(i).transpose());
    cheap_mean_e_(i) = p.mean;
    cheap_var_e_(i) = p.variance;
  }
}

void CoKriging::condition(const Eigen::MatrixXd& Xc, const Eigen::VectorXd& yc, const Eigen::VectorXd& noise_cheap, const Eigen::MatrixXd& Xe,
                          const Eigen::VectorXd& ye, const Eigen::VectorXd& noise_expensive) {
  cheap_.condition(Xc, yc, noise_cheap);
  set_expensive(Xe, ye, noise_expensive);
  delta_.condition(Xe_, delta_data(), delta_noise());
}

void CoKriging::fit(const Eigen::MatrixXd& Xc, const Eigen::VectorXd& yc, const Eigen::VectorXd& noise_cheap, const Eigen::MatrixXd& Xe,
                    const Eigen::VectorXd& ye, const Eigen::VectorXd& noise_expensive, const CoKrigingOptions& options) {
  if (std::string error, field; !options.IsValid(&error, &field)) throw ConfigError(field, error);
  if (Xc.rows() < 2 || Xe.rows() < 2) throw std::invalid_argument("CoKriging: needs at least 2 runs of each fidelity");
  cheap_ = GaussianProcess(lower_, upper_);
  cheap_.fit(Xc, yc, noise_cheap, options.gp);
  set_expensive(Xe, ye, noise_expensive);
  // Grid, then golden section within the cells either side of the best grid value.
  const double step = (options.rho_max - options.rho_min) / (options.rho_grid - 1);
  double best_rho = options.rho_min, best = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < options.rho_grid; ++k) {
    const double r = options.rho_min + step * k;
    const double lml = fit_delta(r, options);
    if (lml > best) best = lml, best_rho = r;
  }
  double a = std::max(options.rho_min, best_rho - step), b = std::min(options.rho_max, best_rho + step);
  double c = b - kInverseGolden * (b - a), e = a + kInverseGolden * (b - a);
  double fc = fit_delta(c, options), fe = fit_delta(e, options);
  for (int k = 0; k < kGoldenSteps; ++k) {
    if (fc > fe) {
      b = e, e = c, fe = fc;
      c = b - kInverseGolden * (b - a);
      fc = fit_delta(c, options);
    } else {
      a = c, c = e, fc = fe;
      e = a + kInverseGolden * (b - a);
      fe = fit_delta(e, options);
    }
  }
  const double refined = fc > fe ? c : e;
  rho_ = std::max(fc, fe) > best ? refined : best_rho;
  fit_delta(rho_, options);
}

GpPrediction CoKriging::predict_cheap(const Eigen::VectorXd& x) const { return cheap_.predict(x); }

GpPrediction CoKriging::predict_delta(const Eigen::VectorXd& x) const { return delta_.predict(x); }

Eigen::VectorXd CoKriging::mean_gradient(const Eigen::VectorXd& x) const {
  return rho_ * cheap_.mean_gradient(x) + delta_.mean_gradient(x);
}

GpPrediction CoKriging::predict(const Eigen::VectorXd& x) const {
  const GpPrediction c = cheap_.predict(x), d = delta_.predict(x);
  const double prior = delta_.prior_variance();
  const double remaining = prior > 0.0 ? std::min(1.0, d.variance / prior) : 1.0;
  return GpPrediction{rho_ * c.mean + d.mean, rho_ * rho_ * c.variance * remaining + d.variance};
}

}  // namespace regocal
