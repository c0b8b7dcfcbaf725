#include "optimizer/linear_parameter.hpp"

#include <cmath>
#include <stdexcept>

namespace regocal {

LinearSolution solve_linear_parameter(const Eigen::VectorXd& f, const Eigen::VectorXd& t, const Eigen::VectorXd& s,
                                      double k0, double lo, double hi) {
  if (f.size() != t.size() || f.size() != s.size() || f.size() == 0) {
    throw std::invalid_argument("solve_linear_parameter: need matching, non-empty fields, targets and sigmas");
  }
  ScaleFitSums sums;
  for (Eigen::Index j = 0; j < f.size(); ++j) sums.add(f(j), t(j), s(j));
  const double sff = sums.sff, sft = sums.sft;
  if (!(sff > 0.0)) throw std::invalid_argument("solve_linear_parameter: every simulated field is zero, k is not determined");
  LinearSolution out;
  out.unclipped = k0 * sft / sff;
  out.value = std::min(hi, std::max(lo, out.unclipped));
  out.clipped = out.value != out.unclipped;
  out.stderr_ = std::abs(k0) / std::sqrt(sff);
  return out;
}

}  // namespace regocal
