#include <catch2/catch.hpp>

#include <cmath>
#include <set>

#include "optimizer/bayes_loop.hpp"

using namespace regocal;

namespace {
// Branin-Hoo on x1 in [-5, 10], x2 in [0, 15]; global minimum 0.397887 at three points.
double branin(double x1, double x2) {
  const double a = 1.0, b = 5.1 / (4.0 * M_PI * M_PI), c = 5.0 / M_PI, r = 6.0, s = 10.0, t = 1.0 / (8.0 * M_PI);
  return a * std::pow(x2 - b * x1 * x1 + c * x1 - r, 2) + s * (1.0 - t) * std::cos(x1) + s;
}
}  // namespace

TEST_CASE("Bayesian loop finds the Branin minimum within 40 evaluations", "[loop]") {
  LoopProblem p;
  p.dimension = 2;
  p.outputs = 1;
  int calls = 0;
  std::set<std::pair<double, double>> seen;
  bool repeated = false;
  p.evaluate = [&](const std::vector<Eigen::VectorXd>& pts) {
    std::vector<Eigen::VectorXd> out;
    for (const auto& u : pts) {
      ++calls;
      repeated = repeated || !seen.insert({u(0), u(1)}).second;
      out.push_back(Eigen::VectorXd::Constant(1, branin(-5.0 + 15.0 * u(0), 15.0 * u(1))));
    }
    return out;
  };
  LoopOptions o;
  o.budget = 40;
  o.seed = 1;
  o.stall_iterations = 40;
  LoopResult r = run_bayes_loop(p, o);
  double best = r.misfits.minCoeff();
  // Evaluations needed to come within 0.01 of the minimum.
  int needed = -1;
  for (Eigen::Index i = 0; i < r.misfits.size(); ++i) {
    if (r.misfits.head(i + 1).minCoeff() <= 0.397887 + 0.01) {
      needed = static_cast<int>(i) + 1;
      break;
    }
  }
  WARN("Branin: best " << best << " after " << calls << " evaluations; within 0.01 after " << needed);
  CHECK(calls <= 40);
  CHECK(best == Approx(0.397887).margin(0.01));
  CHECK(needed > 0);
  CHECK_FALSE(repeated);
}
