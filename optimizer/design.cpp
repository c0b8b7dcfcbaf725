#include "optimizer/design.hpp"

#include <limits>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "optimizer/random.hpp"

namespace regocal {

double min_pairwise_distance(const Eigen::MatrixXd& points) {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    for (Eigen::Index j = i + 1; j < points.rows(); ++j) {
      best = std::min(best, (points.row(i) - points.row(j)).norm());
    }
  }
  return best;
}

Eigen::MatrixXd latin_hypercube(int n, int d, uint64_t seed, int candidates) {
  if (n < 1 || d < 1) throw std::invalid_argument("latin_hypercube: n and d must be at least 1");
  SeededRandom rng(seed);
  Eigen::MatrixXd best;
  double best_distance = -1.0;
  for (int c = 0; c < std::max(1, candidates); ++c) {
    Eigen::MatrixXd x(n, d);
    for (int k = 0; k < d; ++k) {
      std::vector<int> perm(n);
      std::iota(perm.begin(), perm.end(), 0);
      // Fisher-Yates with the portable generator.
      for (int i = n - 1; i > 0; --i) std::swap(perm[i], perm[rng.below(static_cast<uint64_t>(i) + 1)]);
      for (int i = 0; i < n; ++i) x(i, k) = (perm[i] + rng.uniform()) / n;
    }
    double dist = n > 1 ? min_pairwise_distance(x) : 0.0;
    if (dist > best_distance) {
      best_distance = dist;
      best = x;
    }
  }
  return best;
}

}  // namespace regocal
