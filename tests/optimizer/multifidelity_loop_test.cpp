// The two-fidelity loop (optimizer/multifidelity_loop.hpp) on functions with a known bias between
// fidelities: the Forrester pair (f_e = 2 f_c - 20 x, Forrester, Sobester & Keane 2007), and a
// two-target chi^2 whose cheap fidelity reads one target offset by a constant and cannot read the
// other.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

#include "engine/core/errors.hpp"
#include "optimizer/bayes_loop.hpp"

using namespace regocal;

namespace {

double forrester(double x) { return std::pow(6.0 * x - 2.0, 2) * std::sin(12.0 * x - 4.0); }
double forrester_cheap(double x) { return 0.5 * forrester(x) + 10.0 * (x - 0.5) + 5.0; }
constexpr double kForresterMinX = 0.75725, kForresterMin = -6.02074;

// Counts what a loop spends and the best expensive value seen, in order.
struct Ledger {
  double cost = 0.0;
  int expensive = 0, cheap = 0;
  double best = 1e300;
  double cost_at_target = -1.0;  // cost when the best expensive value first came within 0.05 of the minimum
  void expensive_run(double value, double target) {
    cost += 1.0, ++expensive;
    best = std::min(best, value);
    if (cost_at_target < 0 && best <= target + 0.05) cost_at_target = cost;
  }
};

LoopProblem forrester_problem(Ledger& ledger, double relative_cost) {
  LoopProblem p;
  p.dimension = 1;
  p.outputs = 1;
  p.cheap.measures = {true};
  p.cheap.relative_cost = relative_cost;
  p.cheap.evaluate = [&ledger, relative_cost](const std::vector<Eigen::VectorXd>& pts, const std::vector<Fidelity>& fids) {
    std::vector<Observation> out;
    for (size_t i = 0; i < pts.size(); ++i) {
      const double x = pts[i](0);
      if (fids[i] == Fidelity::cheap) {
        ledger.cost += relative_cost, ++ledger.cheap;
        out.push_back(Observation(Eigen::VectorXd::Constant(1, forrester_cheap(x))));
      } else {
        ledger.expensive_run(forrester(x), kForresterMin);
        out.push_back(Observation(Eigen::VectorXd::Constant(1, forrester(x))));
      }
    }
    return out;
  };
  return p;
}

}  // namespace

TEST_CASE("two-fidelity loop: the Forrester minimum confirmed by an expensive run, rho 2 learned, costs accounted", "[loop][multifidelity]") {
  Ledger mf;
  LoopOptions o;
  o.budget = 14;
  o.seed = 3;
  o.stall_iterations = 40;
  LoopResult r = run_bayes_loop(forrester_problem(mf, 0.1), o);
  // The incumbent is an expensive run at Forrester's minimum, and the loop learned rho = 2.
  const double x_best = r.points(r.incumbent, 0);
  INFO("two-fidelity: incumbent x " << x_best << ", " << mf.expensive << " expensive + " << mf.cheap << " cheap runs, cost " << mf.cost);
  CHECK(x_best == Approx(kForresterMinX).margin(0.02));
  CHECK(r.outputs(r.incumbent, 0) == Approx(kForresterMin).margin(0.05));
  REQUIRE(r.surrogates.size() == 1);
  REQUIRE(r.surrogates[0].cokriging() != nullptr);
  CHECK(r.surrogates[0].cokriging()->rho() == Approx(2.0).margin(0.2));
  // Both fidelities ran; the result accounts for each, and the cost stayed within the budget.
  CHECK(r.cheap_points.rows() == mf.cheap);
  CHECK(r.points.rows() == mf.expensive);
  CHECK(mf.cheap > mf.expensive);
  CHECK(r.cost_spent == Approx(mf.cost));
  CHECK(r.cost_spent <= o.budget + 1e-9);

}

TEST_CASE("two-fidelity loop: over 7 seeds, the Forrester minimum for a lower median cost than expensive runs alone", "[loop][multifidelity]") {
  // Cost (expensive-equivalent, cheap runs at 0.1) until the best expensive value seen is within
  // 0.05 of the minimum; measured: two-fidelity median 6.4, expensive only 8.0.
  std::vector<double> two_fidelity, expensive_only;
  for (uint64_t seed = 1; seed <= 7; ++seed) {
    LoopOptions o;
    o.budget = 14;
    o.seed = seed;
    o.stall_iterations = 40;
    Ledger mf;
    run_bayes_loop(forrester_problem(mf, 0.1), o);
    LoopProblem single;
    single.dimension = 1;
    single.outputs = 1;
    Ledger sf;
    single.evaluate = [&sf](const std::vector<Eigen::VectorXd>& pts) {
      std::vector<Observation> out;
      for (const auto& u : pts) {
        sf.expensive_run(forrester(u(0)), kForresterMin);
        out.push_back(Observation(Eigen::VectorXd::Constant(1, forrester(u(0)))));
      }
      return out;
    };
    run_bayes_loop(single, o);
    // Not reached within the budget counts as the budget.
    two_fidelity.push_back(mf.cost_at_target > 0 ? mf.cost_at_target : o.budget);
    expensive_only.push_back(sf.cost_at_target > 0 ? sf.cost_at_target : o.budget);
  }
  std::sort(two_fidelity.begin(), two_fidelity.end());
  std::sort(expensive_only.begin(), expensive_only.end());
  WARN("Forrester, 7 seeds: median cost to within 0.05 of the minimum, two-fidelity " << two_fidelity[3] << ", expensive only " << expensive_only[3]);
  CHECK(two_fidelity[3] < expensive_only[3]);
}

namespace {

// Two targets of a 2-parameter model: y0 = 30 + 10 u0 + 4 u1 (the cheap fidelity reads it 3 higher),
// y1 = 5 u1^2 + u0 (only the expensive fidelity reads it). Truth at (0.3, 0.6).
Eigen::VectorXd two_targets(const Eigen::VectorXd& u) {
  Eigen::VectorXd y(2);
  y << 30.0 + 10.0 * u(0) + 4.0 * u(1), 5.0 * u(1) * u(1) + u(0);
  return y;
}

}  // namespace

TEST_CASE("two-fidelity loop: a target the cheap fidelity cannot read, a biased one, a failed cheap run", "[loop][multifidelity]") {
  const Eigen::VectorXd truth = two_targets((Eigen::VectorXd(2) << 0.3, 0.6).finished());
  const Eigen::VectorXd sigma = (Eigen::VectorXd(2) << 0.3, 0.05).finished();
  LoopProblem p;
  p.dimension = 2;
  p.outputs = 2;
  p.output_sigma = sigma;
  p.misfit = [truth, sigma](const Eigen::VectorXd& y) { return ((y - truth).array() / sigma.array()).square().sum(); };
  p.misfit_threshold = 2.0;
  p.cheap.measures = {true, false};
  p.cheap.relative_cost = 0.2;
  int cheap_failures = 0;
  p.cheap.evaluate = [&](const std::vector<Eigen::VectorXd>& pts, const std::vector<Fidelity>& fids) {
    std::vector<Observation> out;
    for (size_t i = 0; i < pts.size(); ++i) {
      Eigen::VectorXd y = two_targets(pts[i]);
      if (fids[i] == Fidelity::cheap) {
        if (pts[i](0) > 0.9) {  // the cheap fidelity blows up in a corner
          ++cheap_failures;
          Observation failed;
          failed.failure = "speed 90 m/s exceeds max_speed_m_s = 50 (test)";
          out.push_back(failed);
          continue;
        }
        y(0) += 3.0;
        y(1) = std::nan("");
      }
      out.push_back(Observation(y));
    }
    return out;
  };
  LoopOptions o;
  o.budget = 30;
  o.seed = 5;
  o.batch_size = 2;
  LoopResult r = run_bayes_loop(p, o);
  INFO("stop " << r.stop_reason << ", incumbent " << r.points.row(r.incumbent) << ", misfit " << r.misfits(r.incumbent) << ", cost "
               << r.cost_spent << ", cheap " << r.cheap_points.rows() << ", expensive " << r.points.rows());
  CHECK(r.stop_reason == "converged");
  CHECK(r.misfits(r.incumbent) <= 2.0);
  // Output 0 is co-kriged (rho 1, delta -3); output 1 has a GP on the expensive runs alone.
  REQUIRE(r.surrogates[0].cokriging() != nullptr);
  CHECK(r.surrogates[1].gp() != nullptr);
  CHECK(r.surrogates[0].cokriging()->rho() == Approx(1.0).margin(0.1));
  CHECK(r.surrogates[0].cokriging()->predict_delta(r.points.row(r.incumbent).transpose()).mean == Approx(-3.0).margin(0.5));
  // Cheap rows carry NaN for the target they cannot read.
  REQUIRE(r.cheap_points.rows() > 0);
  for (Eigen::Index i = 0; i < r.cheap_outputs.rows(); ++i) CHECK(std::isnan(r.cheap_outputs(i, 1)));
  CHECK(r.cheap_failed == cheap_failures);
  CHECK(static_cast<int>(r.failures.size()) == cheap_failures);
  CHECK(r.cost_spent <= o.budget + 1e-9);
}

TEST_CASE("two-fidelity loop: a bad cheap fidelity is refused naming the field", "[loop][multifidelity]") {
  Ledger ledger;
  LoopOptions o;
  LoopProblem p = forrester_problem(ledger, 1.5);
  try {
    run_bayes_loop(p, o);
    FAIL("relative cost 1.5 accepted");
  } catch (const ConfigError& e) {
    CHECK(std::string(e.what()).find("cheap.relative_cost") != std::string::npos);
  }
  p = forrester_problem(ledger, 0.1);
  p.cheap.measures = {true, false};
  CHECK_THROWS_AS(run_bayes_loop(p, o), std::invalid_argument);
  p = forrester_problem(ledger, 0.1);
  o.budget = 2;
  CHECK_THROWS_AS(run_bayes_loop(p, o), ConfigError);
}
