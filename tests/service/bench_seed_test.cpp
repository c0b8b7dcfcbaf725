// Not a test of behaviour: a hidden helper that fills a database for bench/http_runs_bench.sh.
// Run with: REGOCAL_SEED_DB=FILE REGOCAL_SEED_RUNS=10000 test_service "[.seed]"
// Rows have real canonical forms (box_settle with friction, restitution and seed varied) and so
// real keys; one tiny evaluation is simulated and its result stored under every row, marked
// "bench_fixture" with the key it came from, since the listing being measured never reads them.
#include <cstdlib>

#include "db/database.hpp"
#include "db/run_store.hpp"
#include "engine/evaluator/evaluator.hpp"
#include "service_test_support.hpp"

using namespace regocal;

TEST_CASE("seed a database with runs for the HTTP benchmark", "[.seed]") {
  const char* path = std::getenv("REGOCAL_SEED_DB");
  const char* count = std::getenv("REGOCAL_SEED_RUNS");
  REQUIRE(path != nullptr);
  const long n = count ? std::atol(count) : 10000;
  REQUIRE(n >= 1);
  json base = test::tiny_settle_config();
  RunContext ctx;
  ctx.threads = 1;
  EngineEvaluator engine;
  json real = engine.evaluate(base, ctx).result;
  const std::string source_key = run_key(canonical_form(base));
  json result = real;
  result["bench_fixture"] = "result of run " + source_key + ", stored under every seeded row";

  Database db(path);
  RunStore store(db);
  const std::size_t before = store.count(RunQuery{});
  db.transaction([&] {
    for (long i = 0; i < n; ++i) {
      json c = base;
      c["pairs"]["regolith-regolith"]["sliding_friction"] = 0.1 + 0.8 * static_cast<double>(i % 1000) / 999.0;
      c["pairs"]["regolith-regolith"]["restitution"] = 0.2 + 0.6 * static_cast<double>((i / 1000) % 10) / 9.0;
      c["seed"] = 1 + i / 10000;
      store.insert(canonical_form(c), result, real["wall_s"].get<double>());
    }
  });
  CHECK(store.count(RunQuery{}) == before + static_cast<std::size_t>(n));
}
