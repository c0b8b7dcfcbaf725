#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "optimizer/diagnosis/twin_design.hpp"

using namespace regocal;

// `regocal design` (optimizer/diagnosis/twin_design.hpp): recall ceilings from noncentralities, and
// the ranking of candidate lab measurements by how much each would raise them.

TEST_CASE("the noncentral chi-square survival matches closed forms and a Monte Carlo sample", "[diagnosis][design]") {
  // Central: P(chi2_1 > 9) = erfc(sqrt(4.5)), P(chi2_2 > 9) = exp(-4.5), P(chi2_3 > t) by its closed form.
  CHECK(noncentral_chi2_survival(9.0, 1, 0.0) == Approx(std::erfc(std::sqrt(4.5))).epsilon(1e-10));
  CHECK(noncentral_chi2_survival(9.0, 2, 0.0) == Approx(std::exp(-4.5)).epsilon(1e-10));
  const double t3 = 7.0;
  CHECK(noncentral_chi2_survival(t3, 3, 0.0) ==
        Approx(std::erfc(std::sqrt(t3 / 2)) + std::sqrt(2 * t3 / M_PI) * std::exp(-t3 / 2)).epsilon(1e-10));
  // One degree of freedom: X = (Z + sqrt(lambda))^2, so P(X > t) = Phi(sqrt(l) - sqrt(t)) + Phi(-sqrt(l) - sqrt(t)).
  auto phi = [](double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); };
  for (double lambda : {0.5, 4.0, 15.6, 60.0}) {
    INFO("lambda " << lambda);
    CHECK(noncentral_chi2_survival(9.0, 1, lambda) ==
          Approx(phi(std::sqrt(lambda) - 3.0) + phi(-std::sqrt(lambda) - 3.0)).epsilon(1e-9));
  }
  // Two degrees of freedom (the effects with a length parameter): a seeded sample of
  // (Z1 + sqrt(lambda))^2 + Z2^2, 400,000 draws, within 4 standard errors.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> z;
  for (double lambda : {2.0, 11.1}) {
    const int n = 400000;
    int over = 0;
    for (int i = 0; i < n; ++i) {
      const double a = z(rng) + std::sqrt(lambda), b = z(rng);
      over += a * a + b * b > 12.0;
    }
    const double p = static_cast<double>(over) / n, se = std::sqrt(p * (1 - p) / n);
    INFO("lambda " << lambda << ": sample " << p);
    CHECK(std::abs(noncentral_chi2_survival(12.0, 2, lambda) - p) < 4 * se);
  }
  CHECK_THROWS(noncentral_chi2_survival(9.0, 0, 1.0));
  CHECK_THROWS(noncentral_chi2_survival(9.0, 1, -1.0));
}

TEST_CASE("the design ranking reads the twin's recall ceilings and ranks the measurements that raise them", "[diagnosis][design]") {
  // Stylised set: the current design's ceilings are those of docs/diagnosis.md ("Why cells are
  // missed": rolling 0.07, cohesion 0.03, polydispersity 0.81, mean 0.36-0.39).
  const DesignRanking s = rank_measurements("stylised", 2.0);
  REQUIRE(s.baseline.effects.size() == 7);
  CHECK(s.baseline.mean_recall_ceiling == Approx(0.386).margin(0.01));
  for (const auto& e : s.baseline.effects) {
    INFO(e.effect);
    if (e.effect == "rolling_resistance") {
      CHECK(e.lambda == Approx(2.23).margin(0.2));
      CHECK(e.recall_ceiling == Approx(0.07).margin(0.01));
    }
    if (e.effect == "polydispersity") CHECK(e.recall_ceiling == Approx(0.81).margin(0.02));
    // The threshold is the diagnosis's delta BIC >= 6 on the twin's 20 targets.
    CHECK(e.threshold == Approx(6 + e.dof * std::log(20.0)).epsilon(1e-12));
  }
  // Ranked best first, each row's gain against the current design.
  for (size_t i = 0; i + 1 < s.candidates.size(); ++i) CHECK(s.candidates[i].gain >= s.candidates[i + 1].gain);
  CHECK(s.candidates.front().name == "poured packing to 0.001");
  // Engine set: the packing still leads; the apex, which the stylised set gives its own signature,
  // buys nothing on the engine's heaps (their apex rises with the bottom).
  const DesignRanking e = rank_measurements("engine", 2.0);
  CHECK(e.baseline.mean_recall_ceiling == Approx(0.298).margin(0.01));
  CHECK(e.candidates.front().name == "poured packing to 0.001");
  CHECK(e.candidates.front().gain > 0.05);
  auto gain_of = [](const DesignRanking& r, const std::string& name) {
    for (const auto& c : r.candidates)
      if (c.name == name) return c.gain;
    FAIL("no candidate " << name);
    return 0.0;
  };
  CHECK(gain_of(s, "apex angle to 0.5 deg") > 0.02);
  CHECK(std::abs(gain_of(e, "apex angle to 0.5 deg")) < 0.01);
}

TEST_CASE("the design ranking refuses an unknown coefficient set and a magnitude that is not positive", "[diagnosis][design]") {
  CHECK_THROWS_AS(rank_measurements("fancy", 2.0), ConfigError);
  try {
    rank_measurements("engine", 0.0);
    FAIL("no error");
  } catch (const ConfigError& err) {
    CHECK(std::string(err.what()).find("magnitude") != std::string::npos);
  }
}
