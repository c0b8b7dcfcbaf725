#include <catch2/catch.hpp>

#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/diagnosis/twin.hpp"

using namespace regocal;

// Twins on the reduced lab model (optimizer/diagnosis/reduced_lab.hpp): a hidden effect moves the
// targets by at most m measurement sigma, noise is added, and the base model is diagnosed.

TEST_CASE("a rolling-resistance twin (engine level) is never attributed to another effect", "[diagnosis][twin]") {
  // On the twin's target design rolling resistance is largely absorbed by sliding friction (the
  // heap angles and the packing move together): the honest verdict is rolling_resistance or
  // 'unattributed', never a wrong effect. docs/diagnosis.md gives the measured recall.
  TwinCase c = run_twin_case("rolling_resistance", 4.0, 101);
  INFO("verdict " << c.verdict << ", achieved " << c.achieved << " sigma, truth score p " << c.top_score_p);
  CHECK(c.achieved == Approx(4.0).epsilon(0.01));
  CHECK((c.verdict == "rolling_resistance" || c.verdict == "unattributed"));
}

TEST_CASE("an embedding twin (observation level, 4 sigma) is attributed to embedding", "[diagnosis][twin]") {
  TwinCase c = run_twin_case("embedding", 4.0, 101);
  INFO("verdict " << c.verdict << ", achieved " << c.achieved << " sigma, truth score p " << c.top_score_p);
  CHECK(c.verdict == "embedding");
}

TEST_CASE("a null twin is not flagged and nothing is attributed", "[diagnosis][twin]") {
  TwinCase c = run_twin_case("none", 0.0, 303);
  INFO("verdict " << c.verdict);
  CHECK_FALSE(c.gap_flagged);
  CHECK(c.verdict == "unattributed");
}
