#include "optimizer/gp.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "engine/config/config_reader.hpp"
#include "optimizer/nlopt_search.hpp"
#include "optimizer/option_check.hpp"
#include "optimizer/random.hpp"

namespace regocal {

namespace {

const double kSqrt5 = std::sqrt(5.0);

// Builds K = s2 * Matern(U; l) + diag(n2 + floor) and, when wanted, the per-length-scale
// derivative matrices dK/dlog(l_k) = s2 (5/3)(1 + sqrt5 r) exp(-sqrt5 r) d_k^2 / l_k^2.
Eigen::MatrixXd kernel_matrix(const Eigen::MatrixXd& U, const Eigen::VectorXd& l, double s2, double n2,
                              const Eigen::VectorXd& floor, std::vector<Eigen::MatrixXd>* dl) {
  const Eigen::Index n = U.rows(), d = U.cols();
  Eigen::MatrixXd K(n, n);
  if (dl) dl->assign(d, Eigen::MatrixXd::Zero(n, n));
  for (Eigen::Index i = 0; i < n; ++i) {
    K(i, i) = s2 + n2 + (floor.size() ? floor(i) : 0.0);
    for (Eigen::Index j = 0; j < i; ++j) {
      double r2 = 0.0;
      for (Eigen::Index k = 0; k < d; ++k) {
        double t = (U(i, k) - U(j, k)) / l(k);
        r2 += t * t;
      }
      double r = std::sqrt(r2);
      double e = std::exp(-kSqrt5 * r);
      K(i, j) = K(j, i) = s2 * (1.0 + kSqrt5 * r + 5.0 * r2 / 3.0) * e;
      if (dl) {
        double common = s2 * (5.0 / 3.0) * (1.0 + kSqrt5 * r) * e;
        for (Eigen::Index k = 0; k < d; ++k) {
          double t = (U(i, k) - U(j, k)) / l(k);
          (*dl)[k](i, j) = (*dl)[k](j, i) = common * t * t;
        }
      }
    }
  }
  return K;
}

// Cholesky with escalating jitter: a near-duplicate pair of points makes K numerically singular.
bool robust_cholesky(Eigen::MatrixXd& K, Eigen::LLT<Eigen::MatrixXd>& llt) {
  llt.compute(K);
  if (llt.info() == Eigen::Success) return true;
  double scale = K.diagonal().mean();
  for (double jitter = 1e-12; jitter <= 1e-4; jitter *= 10.0) {
    Eigen::MatrixXd Kj = K;
    Kj.diagonal().array() += jitter * scale;
    llt.compute(Kj);
    if (llt.info() == Eigen::Success) {
      K = Kj;
      return true;
    }
  }
  return false;
}

struct LmlData {
  const Eigen::MatrixXd* U;
  const Eigen::VectorXd* z;
  const Eigen::VectorXd* floor;
};

// Negative log marginal likelihood in log-parameters p = [log l_1..d, log s2, log n2] and its
// gradient: d(-lml)/dp = -0.5 tr((alpha alpha' - K^-1) dK/dp)   (R&W eq. 5.9).
double negative_lml(const std::vector<double>& p, std::vector<double>& grad, void* data) {
  auto* D = static_cast<const LmlData*>(data);
  const Eigen::Index d = D->U->cols(), n = D->U->rows();
  Eigen::VectorXd l(d);
  for (Eigen::Index k = 0; k < d; ++k) l(k) = std::exp(p[k]);
  double s2 = std::exp(p[d]), n2 = std::exp(p[d + 1]);
  std::vector<Eigen::MatrixXd> dl;
  Eigen::MatrixXd K = kernel_matrix(*D->U, l, s2, n2, *D->floor, grad.empty() ? nullptr : &dl);
  Eigen::LLT<Eigen::MatrixXd> llt;
  if (!robust_cholesky(K, llt)) {
    if (!grad.empty()) std::fill(grad.begin(), grad.end(), 0.0);
    return 1e300;
  }
  Eigen::VectorXd alpha = llt.solve(*D->z);
  double logdet = 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
  double value = 0.5 * D->z->dot(alpha) + 0.5 * logdet + 0.5 * n * std::log(2.0 * M_PI);
  if (!grad.empty()) {
    Eigen::MatrixXd W = llt.solve(Eigen::MatrixXd::Identity(n, n)) - alpha * alpha.transpose();
    for (Eigen::Index k = 0; k < d; ++k) grad[k] = 0.5 * (W.cwiseProduct(dl[k])).sum();
    // dK/dlog s2 = signal part of K = K - diag(noise) (off-diagonal exact; diagonal = s2).
    Eigen::MatrixXd Ks = K;
    for (Eigen::Index i = 0; i < n; ++i) Ks(i, i) = s2;
    grad[d] = 0.5 * (W.cwiseProduct(Ks)).sum();
    grad[d + 1] = 0.5 * W.trace() * n2;
  }
  return std::isfinite(value) ? value : 1e300;
}

}  // namespace

double matern52(double r) {
  r = std::abs(r);
  return (1.0 + kSqrt5 * r + 5.0 * r * r / 3.0) * std::exp(-kSqrt5 * r);
}

GaussianProcess::GaussianProcess(Eigen::VectorXd lower, Eigen::VectorXd upper)
    : lower_(std::move(lower)), upper_(std::move(upper)) {
  if (lower_.size() != upper_.size() || lower_.size() == 0) {
    throw std::invalid_argument("GaussianProcess: box bounds must have the same, non-zero size");
  }
  for (Eigen::Index k = 0; k < lower_.size(); ++k) {
    if (!(upper_(k) > lower_(k))) throw std::invalid_argument("GaussianProcess: empty box in coordinate " + std::to_string(k));
  }
  hyper_.length_scales = Eigen::VectorXd::Constant(lower_.size(), 0.3);
}

Eigen::VectorXd GaussianProcess::to_unit(const Eigen::VectorXd& x) const {
  return ((x - lower_).array() / (upper_ - lower_).array()).matrix();
}

Eigen::VectorXd GaussianProcess::input_length_scales() const {
  return (hyper_.length_scales.array() * (upper_ - lower_).array()).matrix();
}

void GaussianProcess::standardise(const Eigen::MatrixXd& X, const Eigen::VectorXd& y,
                                  const Eigen::VectorXd& noise_floor) {
  if (X.cols() != lower_.size()) throw std::invalid_argument("GaussianProcess: input dimension mismatch");
  if (X.rows() != y.size() || X.rows() == 0) throw std::invalid_argument("GaussianProcess: need matching, non-empty X and y");
  if (noise_floor.size() != 0 && noise_floor.size() != y.size()) {
    throw std::invalid_argument("GaussianProcess: noise floor must have one entry per point");
  }
  X_ = X;
  y_raw_ = y;
  floor_raw_ = noise_floor.size() ? noise_floor : Eigen::VectorXd::Zero(y.size());
  U_.resize(X.rows(), X.cols());
  for (Eigen::Index i = 0; i < X.rows(); ++i) U_.row(i) = to_unit(X.row(i).transpose()).transpose();
  y_mean_ = y.mean();
  double var = y.size() > 1 ? (y.array() - y_mean_).square().sum() / (y.size() - 1) : 0.0;
  // A constant output (or a single point) still needs a scale: fall back to the noise floor or 1.
  double floor_mean = floor_raw_.mean();
  y_sd_ = var > 0.0 ? std::sqrt(var) : (floor_mean > 0.0 ? std::sqrt(floor_mean) : (y_mean_ != 0.0 ? std::abs(y_mean_) : 1.0));
  z_ = ((y.array() - y_mean_) / y_sd_).matrix();
  floor_ = (floor_raw_.array() / (y_sd_ * y_sd_)).matrix();
}

void GaussianProcess::factorise() {
  Eigen::MatrixXd K = kernel_matrix(U_, hyper_.length_scales, hyper_.signal_variance, hyper_.noise_variance, floor_, nullptr);
  if (!robust_cholesky(K, chol_)) throw std::runtime_error("GaussianProcess: covariance matrix is not positive definite even with jitter");
  alpha_ = chol_.solve(z_);
}

void GaussianProcess::condition(const Eigen::MatrixXd& X, const Eigen::VectorXd& y, const Eigen::VectorXd& noise_floor) {
  standardise(X, y, noise_floor);
  factorise();
}

bool GpFitOptions::IsValid(std::string* error, std::string* field) const {
  OptionCheck check;
  check.require(restarts >= 0, "restarts", ">= 0 (random starts besides the default one)", restarts);
  // The hyperparameters are searched in log space between each pair of bounds.
  const auto bounds = [&check](const char* lower_name, double lower, const char* upper_name, double upper, const char* unit) {
    check.require(positive().contains(lower), lower_name, std::string("a finite number > 0 (") + unit + ")", lower);
    check.require(std::isfinite(upper) && upper >= lower, upper_name, std::string("finite and >= ") + lower_name + " (" + unit + ")", upper);
  };
  bounds("min_length_scale", min_length_scale, "max_length_scale", max_length_scale, "unit-box units");
  bounds("min_noise_variance", min_noise_variance, "max_noise_variance", max_noise_variance, "standardised output variance");
  bounds("min_signal_variance", min_signal_variance, "max_signal_variance", max_signal_variance, "standardised output variance");
  return check.passed(error, field);
}

void GaussianProcess::fit(const Eigen::MatrixXd& X, const Eigen::VectorXd& y, const Eigen::VectorXd& noise_floor,
                          const GpFitOptions& o) {
  if (std::string error, field; !o.IsValid(&error, &field)) throw ConfigError(field, error);
  standardise(X, y, noise_floor);
  const int d = static_cast<int>(lower_.size());
  const int np = d + 2;
  std::vector<double> lo(np), hi(np);
  for (int k = 0; k < d; ++k) {
    lo[k] = std::log(o.min_length_scale);
    hi[k] = std::log(o.max_length_scale);
  }
  lo[d] = std::log(o.min_signal_variance);
  hi[d] = std::log(o.max_signal_variance);
  lo[d + 1] = std::log(o.min_noise_variance);
  hi[d + 1] = std::log(o.max_noise_variance);

  LmlData data{&U_, &z_, &floor_};
  const NloptObjective objective = [&data](const std::vector<double>& p, std::vector<double>& grad) {
    return negative_lml(p, grad, &data);
  };
  NloptSearch search;
  search.algorithm = nlopt::LD_LBFGS;
  search.lower = lo;
  search.upper = hi;
  search.max_evaluations = 200;
  search.ftol_rel = 1e-9;
  search.reevaluate_after_stop = true;
  SeededRandom rng(o.seed);
  std::vector<double> best_p;
  double best_value = std::numeric_limits<double>::infinity();
  for (int start = 0; start <= o.restarts; ++start) {
    std::vector<double> p(np);
    if (start == 0) {
      // Default start: length 0.3 of the box, unit signal, small noise.
      for (int k = 0; k < d; ++k) p[k] = std::log(0.3);
      p[d] = 0.0;
      p[d + 1] = std::log(std::max(o.min_noise_variance, 1e-6));
    } else {
      for (int k = 0; k < np; ++k) p[k] = rng.uniform(lo[k], hi[k]);
      p[d] = rng.uniform(std::log(0.3), std::log(3.0));  // standardised output: s2 near 1
    }
    for (int k = 0; k < np; ++k) p[k] = std::min(hi[k], std::max(lo[k], p[k]));
    // L-BFGS stops with a roundoff error near flat optima; the point it reached is still usable.
    const double value = run_nlopt(search, objective, p).value;
    if (value < best_value) {
      best_value = value;
      best_p = p;
    }
  }
  hyper_.length_scales.resize(d);
  for (int k = 0; k < d; ++k) hyper_.length_scales(k) = std::exp(best_p[k]);
  hyper_.signal_variance = std::exp(best_p[d]);
  hyper_.noise_variance = std::exp(best_p[d + 1]);
  factorise();
}

double GaussianProcess::log_marginal_likelihood() const {
  if (X_.rows() == 0) throw std::logic_error("GaussianProcess: log_marginal_likelihood before fit");
  const double n = static_cast<double>(z_.size());
  const double logdet = 2.0 * chol_.matrixL().toDenseMatrix().diagonal().array().log().sum();
  return -0.5 * z_.dot(alpha_) - 0.5 * logdet - 0.5 * n * std::log(2.0 * M_PI) - n * std::log(y_sd_);
}

GpPrediction GaussianProcess::predict(const Eigen::VectorXd& x) const {
  if (X_.rows() == 0) throw std::logic_error("GaussianProcess: predict before fit");
  Eigen::VectorXd u = to_unit(x);
  const Eigen::Index n = U_.rows();
  Eigen::VectorXd k(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    double r = std::sqrt((((U_.row(i).transpose() - u).array() / hyper_.length_scales.array()).square()).sum());
    k(i) = hyper_.signal_variance * matern52(r);
  }
  GpPrediction p;
  p.mean = y_mean_ + y_sd_ * k.dot(alpha_);
  Eigen::VectorXd v = chol_.matrixL().solve(k);
  double var = hyper_.signal_variance - v.squaredNorm();
  p.variance = std::max(0.0, var) * y_sd_ * y_sd_;
  return p;
}

Eigen::VectorXd GaussianProcess::mean_gradient(const Eigen::VectorXd& x) const {
  // d k(r)/d u_k = -s2 (5/3)(1 + sqrt5 r) exp(-sqrt5 r) (u_k - U_ik) / l_k^2  (smooth at r = 0).
  Eigen::VectorXd u = to_unit(x);
  const Eigen::Index n = U_.rows(), d = u.size();
  Eigen::VectorXd g = Eigen::VectorXd::Zero(d);
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::VectorXd diff = u - U_.row(i).transpose();
    double r = std::sqrt(((diff.array() / hyper_.length_scales.array()).square()).sum());
    double c = -hyper_.signal_variance * (5.0 / 3.0) * (1.0 + kSqrt5 * r) * std::exp(-kSqrt5 * r) * alpha_(i);
    g += c * (diff.array() / hyper_.length_scales.array().square()).matrix();
  }
  return (g.array() * y_sd_ / (upper_ - lower_).array()).matrix();
}

}  // namespace regocal
