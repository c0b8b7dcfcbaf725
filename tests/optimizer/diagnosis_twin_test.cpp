#include <catch2/catch.hpp>

#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/diagnosis/twin.hpp"

using namespace regocal;

// Twins on the reduced lab model (optimizer/diagnosis/reduced_lab.hpp): a hidden effect moves the
// targets it acts on by m measurement sigma (RMS), noise is added, and the base model is
// diagnosed. The noise seeds are those of the quick matrix's cells (seed 11 + 7919 * cell).

TEST_CASE("a rolling-resistance twin (engine level, 4 sigma) is attributed to rolling resistance", "[diagnosis][twin]") {
  // The base fit absorbs most of it by raising sliding friction up the flat end of the repose
  // law (the score at the incumbent is small); the apex angle and the poured packing keep a
  // signature sliding friction cannot make, and the full refit finds it.
  TwinCase c = run_twin_case("rolling_resistance", 4.0, 11 + 7919 * 2);
  INFO("verdict " << c.verdict << ", achieved " << c.achieved << " sigma (peak " << c.peak << "), truth score p " << c.top_score_p);
  CHECK(c.achieved == Approx(4.0).epsilon(0.01));
  CHECK(c.gap_flagged);
  REQUIRE(c.selected.size() == 1);
  CHECK(c.verdict == "rolling_resistance");
}

TEST_CASE("an embedding twin (observation level, 4 sigma) is attributed to embedding", "[diagnosis][twin]") {
  TwinCase c = run_twin_case("embedding", 4.0, 11 + 7919 * 17);
  INFO("verdict " << c.verdict << ", achieved " << c.achieved << " sigma, truth score p " << c.top_score_p);
  REQUIRE(c.selected.size() == 1);
  CHECK(c.verdict == "embedding");
  CHECK(c.top_score_p < 1e-6);
}

TEST_CASE("a null twin is not flagged and nothing is attributed", "[diagnosis][twin]") {
  TwinCase c = run_twin_case("none", 0.0, 303);
  INFO("verdict " << c.verdict);
  CHECK_FALSE(c.gap_flagged);
  CHECK(c.verdict == "unattributed");
}

TEST_CASE("the quick twin matrix meets the false-flag and wrong-attribution targets", "[diagnosis][twin][matrix]") {
  // `regocal diagnose-twin --quick`: one noise realisation per (effect, magnitude) cell. Issue
  // targets: recall >= 0.8 at 2 sigma, false flags <= 5 %, confident wrong <= 10 %. Reached (and
  // asserted): recall 0.43 at 2 sigma, 0.86 at 4 sigma; the 2-sigma recall target is NOT met
  // (docs/diagnosis.md: rolling resistance, cohesion and the repose operator are not separable at
  // 2 sigma on this target design).
  TwinOptions o;
  TwinReport r = run_twin_matrix(o);
  REQUIRE(r.recall.size() == 3);
  INFO("recall " << r.recall[0].second << " " << r.recall[1].second << " " << r.recall[2].second << ", false flags "
                 << r.false_flag_rate << ", wrong " << r.wrong_attribution_rate);
  CHECK(r.recall[1].second >= 0.42);
  CHECK(r.recall[2].second >= 0.85);
  CHECK(r.false_flag_rate <= 0.05);
  CHECK(r.wrong_attribution_rate <= 0.10);
}
