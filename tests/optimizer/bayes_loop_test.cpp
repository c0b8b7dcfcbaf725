#include <catch2/catch.hpp>

#include <cmath>
#include <set>

#include "engine/core/errors.hpp"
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
    std::vector<Observation> out;
    for (const auto& u : pts) {
      ++calls;
      repeated = repeated || !seen.insert({u(0), u(1)}).second;
      out.push_back(Observation(Eigen::VectorXd::Constant(1, branin(-5.0 + 15.0 * u(0), 15.0 * u(1)))));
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

namespace {
// A smooth bowl with its minimum 0 at (0.6, 0.4); every point with u0 < 0.25 "blows up".
Observation bowl_or_failure(const Eigen::VectorXd& u) {
  if (u(0) < 0.25) {
    Observation failed;
    failed.failure = "speed 80 m/s exceeds max_speed_m_s = 50 at step 1200 (test)";
    return failed;
  }
  return Observation(Eigen::VectorXd::Constant(1, std::pow(u(0) - 0.6, 2) + std::pow(u(1) - 0.4, 2)));
}
}  // namespace

TEST_CASE("a failed evaluation is recorded and left out; the loop goes on to the minimum", "[loop][failure]") {
  LoopProblem p;
  p.dimension = 2;
  p.outputs = 1;
  int calls = 0;
  p.evaluate = [&](const std::vector<Eigen::VectorXd>& pts) {
    std::vector<Observation> out;
    for (const auto& u : pts) ++calls, out.push_back(bowl_or_failure(u));
    return out;
  };
  LoopOptions o;
  o.budget = 25;
  o.seed = 4;
  o.stall_iterations = 25;
  LoopResult r = run_bayes_loop(p, o);
  // The Latin hypercube's 5 points put one in every fifth of u0, so one start point fails.
  REQUIRE(r.failures.size() >= 1);
  CHECK(r.failures.front().find("max_speed_m_s") != std::string::npos);
  CHECK(r.failed_points.rows() == static_cast<Eigen::Index>(r.failures.size()));
  for (Eigen::Index i = 0; i < r.failed_points.rows(); ++i) CHECK(r.failed_points(i, 0) < 0.25);
  // Only successful points reach the data and the surrogate; every request counted in the budget.
  CHECK(r.points.rows() + r.failed_points.rows() == calls);
  CHECK(calls <= 25);
  for (Eigen::Index i = 0; i < r.points.rows(); ++i) CHECK(r.points(i, 0) >= 0.25);
  CHECK(r.misfits.allFinite());
  CHECK(r.misfits.minCoeff() < 0.01);
}

TEST_CASE("a start with fewer than two successful points ends the loop naming the failure", "[loop][failure]") {
  LoopProblem p;
  p.dimension = 1;
  p.outputs = 1;
  p.evaluate = [](const std::vector<Eigen::VectorXd>& pts) {
    std::vector<Observation> out(pts.size());
    for (auto& o : out) o.failure = "non-finite position of particle 17 at step 40 (test)";
    return out;
  };
  LoopOptions o;
  o.budget = 10;
  try {
    run_bayes_loop(p, o);
    FAIL("no error");
  } catch (const SimulationError& e) {
    CHECK(std::string(e.what()).find("5 of the 5 start points failed") != std::string::npos);
    CHECK(std::string(e.what()).find("particle 17") != std::string::npos);
  }
}

TEST_CASE("observations that carry their own noise set the floor; no point is re-run for it", "[loop][noise]") {
  // Output 0 is a bowl in u with the noise of an S-seed mean: variance 0.04 at half the points,
  // 0.08 at the other half; the floor is their mean, 0.06, and the replicate phase never runs.
  LoopProblem p;
  p.dimension = 1;
  p.outputs = 1;
  int calls = 0;
  p.evaluate = [&](const std::vector<Eigen::VectorXd>& pts) {
    std::vector<Observation> out;
    for (const auto& u : pts) {
      Observation obs(Eigen::VectorXd::Constant(1, 10.0 * std::pow(u(0) - 0.3, 2)));
      obs.noise_variance = Eigen::VectorXd::Constant(1, (calls++ % 2 == 0) ? 0.04 : 0.08);
      out.push_back(obs);
    }
    return out;
  };
  int replicate_calls = 0;
  p.replicate = [&](const Eigen::VectorXd& u, int r) {
    replicate_calls += r;
    return std::vector<Observation>(static_cast<size_t>(r), Observation(Eigen::VectorXd::Constant(1, u(0))));
  };
  LoopOptions o;
  o.budget = 12;
  o.noise_replicates = 2;
  o.stall_iterations = 12;
  LoopResult r = run_bayes_loop(p, o);
  CHECK(replicate_calls == 0);
  CHECK(r.noise_source == "replicates");
  const int n = static_cast<int>(r.points.rows());
  const double expected = (0.04 * ((n + 1) / 2) + 0.08 * (n / 2)) / n;
  CHECK(r.noise_variance(0) == Approx(expected).epsilon(1e-12));
  // Without their own noise the same problem measures it at noise sites.
  int k = 0;
  p.evaluate = [&](const std::vector<Eigen::VectorXd>& pts) {
    std::vector<Observation> out;
    for (const auto& u : pts) out.push_back(Observation(Eigen::VectorXd::Constant(1, 10.0 * std::pow(u(0) - 0.3, 2) + 0.1 * (k++ % 3))));
    return out;
  };
  LoopResult sites = run_bayes_loop(p, o);
  CHECK(replicate_calls >= 2);
  CHECK(sites.noise_source == "noise sites");
}

namespace {
// Two outputs: y0 = 4 u0 sees the first coordinate, y1 = 0.2 u1 barely sees the second; targets
// at u = (0.5, 0.5), sigma 1 each, chi^2 threshold 2. Every start point of the 5-point design is
// then within the threshold in u1 (|0.2 du1| <= 0.1): a misfit rule alone converges wherever u0 fits.
LoopProblem weak_direction_problem(int& calls) {
  LoopProblem p;
  p.dimension = 2;
  p.outputs = 2;
  p.evaluate = [&calls](const std::vector<Eigen::VectorXd>& pts) {
    std::vector<Observation> out;
    for (const auto& u : pts) {
      ++calls;
      Eigen::VectorXd y(2);
      y << 4.0 * u(0), 0.2 * u(1);
      out.push_back(Observation(y));
    }
    return out;
  };
  p.misfit = [](const Eigen::VectorXd& y) { return std::pow(y(0) - 2.0, 2) + std::pow(y(1) - 0.1, 2); };
  p.output_sigma = Eigen::VectorXd::Ones(2);
  p.misfit_threshold = 2.0;
  return p;
}
}  // namespace

TEST_CASE("an undetermined direction is probed at +-h along it before the loop converges, 3 rounds at most", "[loop][probe]") {
  LoopOptions o;
  o.budget = 40;
  o.seed = 3;
  int calls = 0;
  LoopProblem p = weak_direction_problem(calls);
  const LoopResult plain = run_bayes_loop(p, o);
  REQUIRE(plain.stop_reason == "converged");
  CHECK(plain.probe_points == 0);
  const int plain_calls = calls;

  SECTION("a rule that always holds changes nothing") {
    calls = 0;
    int asked = 0;
    p.determined = [&asked](const auto&, const Eigen::VectorXd&, const Eigen::VectorXd&) {
      ++asked;
      return Determination{};
    };
    const LoopResult r = run_bayes_loop(p, o);
    CHECK(asked >= 1);
    CHECK(r.probe_points == 0);
    CHECK(calls == plain_calls);
    CHECK(r.points == plain.points);
  }
  SECTION("a direction never determined: 3 rounds of up to 2 points along it, then converged") {
    calls = 0;
    std::vector<Eigen::VectorXd> asked_at;
    p.determined = [&asked_at](const auto&, const Eigen::VectorXd& u, const Eigen::VectorXd&) {
      asked_at.push_back(u);
      Determination d;
      d.determined = false;
      d.direction = Eigen::Vector2d(0.0, 1.0);
      d.direction_sd = 0.2;  // inside [0.1, 0.25]: h = 0.2, 0.3, 0.4
      return d;
    };
    const LoopResult r = run_bayes_loop(p, o);
    CHECK(r.stop_reason == "converged");
    REQUIRE(asked_at.size() == 3);  // rounds spent: the rule is not asked again
    // Each round's pair sits at the incumbent it was asked at, +-h in u1 (clipped to the box), u0
    // unchanged; a clipped point that repeats a tried one is dropped (never run twice).
    std::vector<Eigen::VectorXd> expected;
    std::vector<Eigen::VectorXd> tried(plain.points.rows());
    for (Eigen::Index i = 0; i < plain.points.rows(); ++i) tried[static_cast<size_t>(i)] = plain.points.row(i).transpose();
    for (int round = 0; round < 3; ++round) {
      const double h = 0.2 * (1.0 + 0.5 * round);
      for (double sign : {1.0, -1.0}) {
        Eigen::VectorXd q = asked_at[static_cast<size_t>(round)];
        q(1) = std::clamp(q(1) + sign * h, 0.0, 1.0);
        bool repeat = false;
        for (const auto& t : tried) repeat = repeat || (t - q).norm() < 1e-6;
        if (!repeat) expected.push_back(q), tried.push_back(q);
      }
    }
    CHECK(expected.size() >= 4);
    REQUIRE(r.probe_points == static_cast<int>(expected.size()));
    CHECK(calls == plain_calls + r.probe_points);
    const Eigen::Index first = r.points.rows() - r.probe_points;
    for (size_t i = 0; i < expected.size(); ++i) {
      const Eigen::VectorXd q = r.points.row(first + static_cast<Eigen::Index>(i)).transpose();
      INFO("probe " << i << ": " << q.transpose() << " expected " << expected[i].transpose());
      CHECK((q - expected[i]).norm() == Approx(0.0).margin(1e-12));
    }
  }
  SECTION("determined once both sides are measured: one round, the pair symmetric about the incumbent") {
    calls = 0;
    int rounds = 0;
    p.determined = [&rounds](const auto&, const Eigen::VectorXd&, const Eigen::VectorXd&) {
      Determination d;
      d.determined = rounds++ > 0;
      d.direction = Eigen::Vector2d(0.6, 0.8);
      d.direction_sd = 5.0;  // beyond the range: h = 0.25
      return d;
    };
    const LoopResult r = run_bayes_loop(p, o);
    CHECK(r.stop_reason == "converged");
    REQUIRE(r.probe_points == 2);
    const Eigen::VectorXd a = r.points.row(r.points.rows() - 2).transpose(), b = r.points.row(r.points.rows() - 1).transpose();
    const Eigen::VectorXd centre = plain.points.row(plain.incumbent).transpose();
    // Unclipped (the incumbent sits inside the box by more than 0.25 along the direction) the pair
    // is centre +- 0.25 (0.6, 0.8).
    if ((a - b).norm() == Approx(0.5).margin(1e-9)) {
      CHECK(((a + b) / 2.0 - centre).norm() == Approx(0.0).margin(1e-9));
      CHECK((a - centre).dot(Eigen::Vector2d(0.6, 0.8)) == Approx(0.25).margin(1e-9));
    } else {
      CHECK((a - b).norm() < 0.5);  // clipped by the box
    }
  }
  SECTION("no budget left: no probe") {
    o.budget = static_cast<int>(plain.points.rows()) + 1;
    p.determined = [](const auto&, const Eigen::VectorXd&, const Eigen::VectorXd&) {
      Determination d;
      d.determined = false;
      d.direction = Eigen::Vector2d(0.0, 1.0);
      return d;
    };
    const LoopResult r = run_bayes_loop(p, o);
    CHECK(r.probe_points == 0);
    CHECK(r.stop_reason == "converged");
  }
}

TEST_CASE("a stall with a parameter undetermined probes before it stops", "[loop][probe]") {
  // The threshold is out of reach (0), so the loop can only stall; with the rule saying u1 is
  // undetermined, its last iterations without improvement are probe rounds.
  LoopOptions o;
  o.budget = 60;
  o.seed = 2;
  o.stall_iterations = 3;
  int calls = 0;
  LoopProblem p = weak_direction_problem(calls);
  p.misfit = [](const Eigen::VectorXd& y) { return 1.0 + std::pow(y(0) - 2.0, 2) + std::pow(y(1) - 0.1, 2); };
  p.misfit_threshold = 0.0;
  const LoopResult plain = run_bayes_loop(p, o);
  REQUIRE(plain.stop_reason == "stalled");
  CHECK(plain.probe_points == 0);
  int asked = 0;
  p.determined = [&asked](const auto&, const Eigen::VectorXd&, const Eigen::VectorXd&) {
    ++asked;
    Determination d;
    d.determined = false;
    d.direction = Eigen::Vector2d(0.0, 1.0);
    d.direction_sd = 0.1;
    return d;
  };
  const LoopResult r = run_bayes_loop(p, o);
  CHECK(r.stop_reason == "stalled");
  CHECK(asked == 3);  // the rounds, then the stall
  CHECK(r.probe_points >= 4);
  CHECK(r.points.rows() >= plain.points.rows() + r.probe_points);
}
