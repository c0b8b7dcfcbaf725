#pragma once
// The surrogate of one calibration output as the steps after the loop use it (Ceres on the means,
// the linear solve, the plots, the result): a Gaussian process on the expensive runs, or, for an
// output that a job's cheap fidelity also measures, the two-fidelity co-kriging model of the
// expensive fidelity (optimizer/cokriging.hpp). Both predict the expensive fidelity; which one it
// is matters only to the report (rho, the discrepancy).
#include <Eigen/Dense>
#include <cmath>
#include <variant>
#include <vector>

#include "optimizer/cokriging.hpp"
#include "optimizer/gp.hpp"

namespace regocal {

class OutputSurrogate {
 public:
  OutputSurrogate() = default;
  explicit OutputSurrogate(GaussianProcess gp) : model_(std::move(gp)) {}
  explicit OutputSurrogate(CoKriging ck) : model_(std::move(ck)) {}

  GpPrediction predict(const Eigen::VectorXd& x) const {
    return std::visit([&x](const auto& m) { return m.predict(x); }, model_);
  }
  Eigen::VectorXd mean_gradient(const Eigen::VectorXd& x) const {
    return std::visit([&x](const auto& m) { return m.mean_gradient(x); }, model_);
  }
  // The GP of a single-fidelity output, null for a two-fidelity one (and the other way round).
  const GaussianProcess* gp() const { return std::get_if<GaussianProcess>(&model_); }
  const CoKriging* cokriging() const { return std::get_if<CoKriging>(&model_); }
  GaussianProcess* gp() { return std::get_if<GaussianProcess>(&model_); }
  CoKriging* cokriging() { return std::get_if<CoKriging>(&model_); }

 private:
  std::variant<GaussianProcess, CoKriging> model_;
};

// Mean and sd of every output's model at u (GaussianProcess or OutputSurrogate, one per output).
template <class Model>
void predict_all(const std::vector<Model>& models, const Eigen::VectorXd& u, Eigen::VectorXd& mean, Eigen::VectorXd& sd) {
  mean.resize(static_cast<Eigen::Index>(models.size()));
  sd.resize(mean.size());
  for (size_t i = 0; i < models.size(); ++i) {
    const GpPrediction p = models[i].predict(u);
    mean(static_cast<Eigen::Index>(i)) = p.mean;
    sd(static_cast<Eigen::Index>(i)) = std::sqrt(p.variance);
  }
}

}  // namespace regocal
