// A LIGGGHTS run through the run cache, as every command runs it: simulated once, served from the
// cache after, under a key of its own (the backend and the LIGGGHTS version are in it), and stored
// with the LIGGGHTS record. A small heap (2 mm grains in a 14 mm tube, ~300 grains: a few seconds).
#include "db/cached_evaluator.hpp"
#include "db/database.hpp"
#include "db/run_store.hpp"
#include "service_test_support.hpp"
#include "tests/support/small_heap.hpp"

using namespace regocal;

TEST_CASE("a liggghts run is simulated once, cached under a key of its own, and stored with its LIGGGHTS record", "[service][liggghts]") {
  json c = test::small_heap_config();
  c["pairs"]["lhs1-lhs1"].erase("surface_energy_J_m2");
  c["output"] = {{"interval_s", 1.0}};
  json lig = c;
  lig["engine"] = "liggghts";

  Database db(":memory:");
  EngineEvaluator engine;
  CachedEvaluator cache(db, engine);
  RunContext ctx;
  ctx.threads = 1;
  const Evaluation first = cache.evaluate(lig, ctx);
  CHECK_FALSE(first.cached);
  CHECK(first.result.at("engine") == "liggghts");
  INFO(first.result.value("invalid_reason", ""));
  CHECK(first.result.at("heap_height_m").get<double>() > 0.002);
  CHECK(first.result.at("particles").get<int>() > 200);
  const Evaluation again = cache.evaluate(lig, ctx);
  CHECK(again.cached);
  CHECK(again.key == first.key);
  CHECK(again.result.at("angles_deg") == first.result.at("angles_deg"));
  CHECK(again.result.at("liggghts").at("version") == first.result.at("liggghts").at("version"));
  // The embedded engine's run of the same experiment fields is another run.
  json two_ranks = lig;
  two_ranks["liggghts"] = {{"ranks", 2}};
  CHECK(run_key(canonical_run_form(c)) != first.key);
  CHECK(run_key(canonical_run_form(two_ranks)) != first.key);
  CHECK(RunStore(db).count(RunQuery{}) == 1);
}
