#include "optimizer/calibration_misfit.hpp"

#include <algorithm>

#include "optimizer/linear_parameter.hpp"

namespace regocal::detail {

std::vector<double> Misfit::scales(const Eigen::VectorXd& y) const {
  std::vector<double> alpha(linear.size(), 1.0);
  for (size_t l = 0; l < linear.size(); ++l) {
    ScaleFitSums sums;
    for (size_t j = 0; j < targets.size(); ++j) {
      if (linear_of[j] != static_cast<int>(l)) continue;
      sums.add(y(static_cast<Eigen::Index>(j)), targets[j], sigmas[j]);
    }
    if (sums.sff > 0.0) alpha[l] = std::min(linear[l].hi, std::max(linear[l].lo, sums.sft / sums.sff));
  }
  return alpha;
}

double Misfit::operator()(const Eigen::VectorXd& y) const {
  auto alpha = scales(y);
  double chi2 = 0.0;
  for (size_t j = 0; j < targets.size(); ++j) {
    double a = linear_of[j] >= 0 ? alpha[static_cast<size_t>(linear_of[j])] : 1.0;
    double r = (a * y(static_cast<Eigen::Index>(j)) - targets[j]) / sigmas[j];
    chi2 += r * r;
  }
  return chi2;
}

Misfit build_misfit(const JobSpec& spec) {
  Misfit misfit;
  std::vector<std::string> linear_names;
  for (const auto& p : spec.parameters) {
    if (!p.linear) continue;
    linear_names.push_back(p.name);
    misfit.linear.push_back({p.lower / p.reference, p.upper / p.reference});
  }
  for (const auto& t : spec.targets) {
    misfit.targets.push_back(t.value);
    misfit.sigmas.push_back(t.sigma);
    auto it = std::find(linear_names.begin(), linear_names.end(), t.depends_linearly_on);
    misfit.linear_of.push_back(t.depends_linearly_on.empty() || it == linear_names.end() ? -1 : static_cast<int>(it - linear_names.begin()));
  }
  return misfit;
}

std::vector<int> linear_group_sizes(const Misfit& misfit) {
  std::vector<int> size(misfit.linear.size(), 0);
  for (int l : misfit.linear_of) {
    if (l >= 0) ++size[static_cast<size_t>(l)];
  }
  return size;
}

double expected_misfit(const Misfit& misfit, const std::vector<int>& linear_group_size, const Eigen::VectorXd& sigma,
                       const Eigen::VectorXd& noise) {
  // Each residual has variance sigma^2 + noise^2, in units of sigma^2 that is 1 + noise/sigma^2. A
  // target whose linear parameter is solved from n_l targets keeps (n_l - 1)/n_l of that (one
  // degree of freedom per profiled parameter; exact for equal weights): a target that alone
  // determines its k has residual 0, whatever its noise.
  double e = 0.0;
  for (Eigen::Index j = 0; j < sigma.size(); ++j) {
    const int l = misfit.linear_of[static_cast<size_t>(j)];
    const double kept = l >= 0 ? (linear_group_size[static_cast<size_t>(l)] - 1.0) / linear_group_size[static_cast<size_t>(l)] : 1.0;
    e += kept * (1.0 + noise(j) / (sigma(j) * sigma(j)));
  }
  return e;
}

}  // namespace regocal::detail
