#include <catch2/catch.hpp>

#include <set>
#include <sstream>

#include "db/run_store.hpp"
#include "db_test_support.hpp"

using namespace regocal;

namespace {

// A run whose inputs look like a real calibration config: a sliding friction per pair.
json friction_canonical(int i, double friction) {
  json c = {{"experiment", i % 2 == 0 ? "repose" : "box_settle"},
            {"engine_version", "regocal-engine-test"},
            {"simulant", i % 3 == 0 ? "LHS-1" : "JSC-1A"},
            {"seed", i},
            {"fidelity", "coarse"},
            {"pairs", {{"regolith-regolith", {{"sliding_friction", friction}}},
                       {"regolith-steel", {{"sliding_friction", 0.3}}}}},
            {"particles", {{"radii_m", {1e-3, 2e-3 + i * 1e-5}}}}};
  return c;
}

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> cells;
  std::string cur;
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cur += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cur += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      cells.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  cells.push_back(cur);
  return cells;
}

}  // namespace

TEST_CASE("run keys are the SHA-256 of the sorted canonical JSON and change with every input") {
  // Known vector: SHA-256 of the two bytes "{}" (as printed by `printf {} | sha256sum`).
  CHECK(run_key(json::object()) == "44136fa355b3678a1146ad16f7e8649e94fb4fc21fe77e8310c060f61caaff8a");
  json a = json::parse(R"({"experiment":"repose","engine_version":"v1","seed":3,"pairs":{"a-b":{"mu":0.5}}})");
  json b = json::parse(R"({"pairs":{"a-b":{"mu":0.5}},"seed":3,"engine_version":"v1","experiment":"repose"})");
  CHECK(run_key(a) == run_key(b));  // written in another order, same run
  CHECK(run_key(a).size() == 64);
  json v2 = a;
  v2["engine_version"] = "v2";
  CHECK(run_key(v2) != run_key(a));
  json seed = a;
  seed["seed"] = 4;
  CHECK(run_key(seed) != run_key(a));
  json mu = a;
  mu["pairs"]["a-b"]["mu"] = 0.5000000000000001;  // one ulp away is another run
  CHECK(run_key(mu) != run_key(a));
  json exp = a;
  exp["experiment"] = "box_settle";
  CHECK(run_key(exp) != run_key(a));
}

TEST_CASE("insert then lookup returns the stored run, a second insert of the key is refused") {
  Database db(":memory:");
  RunStore store(db);
  json canon = friction_canonical(3, 0.42);
  json results = {{"angle_of_repose_deg", 33.5}, {"particles", 1200}};
  CHECK_FALSE(store.lookup(run_key(canon)));
  const double before = unix_now_s();
  REQUIRE(store.insert(canon, results, 12.25));
  auto r = store.lookup(run_key(canon));
  REQUIRE(r);
  CHECK(r->key == run_key(canon));
  CHECK(r->experiment == "box_settle");
  CHECK(r->engine_version == "regocal-engine-test");
  CHECK(r->simulant == std::optional<std::string>("LHS-1"));
  CHECK(r->seed == std::optional<std::int64_t>(3));
  CHECK(r->fidelity == std::optional<std::string>("coarse"));
  CHECK(r->inputs == canon);
  CHECK(r->results["angle_of_repose_deg"].get<double>() == Approx(33.5).epsilon(1e-15));
  CHECK(r->wall_s == Approx(12.25).epsilon(1e-15));
  CHECK(r->created_at_s >= before - 1e-3);
  CHECK(r->created_at_s <= unix_now_s() + 1e-3);
  CHECK_FALSE(store.insert(canon, json{{"angle_of_repose_deg", 99.0}}, 1.0));
  CHECK(store.lookup(run_key(canon))->results["angle_of_repose_deg"].get<double>() == Approx(33.5));
  // Required canonical fields are named when missing.
  CHECK_THROWS_WITH(store.insert(json{{"experiment", "x"}}, json::object(), 1.0), Catch::Contains("engine_version"));
}

TEST_CASE("queries filter by experiment, simulant, time and parameter ranges and page without gaps") {
  Database db(":memory:");
  RunStore store(db);
  const int n = 40;
  std::vector<double> friction(n);
  for (int i = 0; i < n; ++i) {
    friction[i] = 0.05 + 0.02 * i;  // 0.05 .. 0.83
    REQUIRE(store.insert(friction_canonical(i, friction[i]), json{{"distance_m", i * 1.0}}, 1.0));
    // Pin creation times one minute apart so time windows are exact.
    Statement s(db, "UPDATE runs SET created_at = ? WHERE key = ?");
    s.bind(1, 1.7e9 + 60.0 * i).bind(2, run_key(friction_canonical(i, friction[i]))).run();
  }
  auto expected = [&](auto pred) {
    size_t c = 0;
    for (int i = 0; i < n; ++i) c += pred(i) ? 1 : 0;
    return c;
  };

  RunQuery q;
  q.params.push_back(parse_param_range("pairs.regolith-regolith.sliding_friction=0.2:0.5"));
  const size_t in_range = expected([&](int i) { return friction[i] >= 0.2 && friction[i] <= 0.5; });
  REQUIRE(in_range == 15);
  CHECK(store.count(q) == in_range);
  auto page = store.query(q);
  CHECK(page.runs.size() == in_range);
  for (const auto& r : page.runs) {
    double f = r.inputs["pairs"]["regolith-regolith"]["sliding_friction"].get<double>();
    CHECK(f >= 0.2);
    CHECK(f <= 0.5);
  }

  // Filters combine; pair names match in either order; array elements by index.
  q.experiment = "repose";
  CHECK(store.count(q) == expected([&](int i) { return i % 2 == 0 && friction[i] >= 0.2 && friction[i] <= 0.5; }));
  RunQuery q2;
  q2.simulant = "LHS-1";
  q2.params.push_back(parse_param_range("pairs.steel-regolith.sliding_friction=0.3:0.3"));
  q2.params.push_back(parse_param_range("particles.radii_m[1]=0.0021:"));
  CHECK(store.count(q2) == expected([&](int i) { return i % 3 == 0 && 2e-3 + i * 1e-5 >= 0.0021; }));

  RunQuery window;
  window.created_from_s = 1.7e9 + 60.0 * 5;
  window.created_until_s = 1.7e9 + 60.0 * 10;
  auto w = store.query(window);
  REQUIRE(w.runs.size() == 5);
  CHECK(w.runs.front().seed == std::optional<std::int64_t>(9));  // newest first
  CHECK(w.runs.back().seed == std::optional<std::int64_t>(5));

  // Keyset pages of 7 visit every run exactly once, newest first.
  RunQuery all;
  all.limit = 7;
  all.with_json = false;
  std::vector<std::string> seen;
  double last_t = 1e300;
  int pages = 0;
  for (;;) {
    auto p = store.query(all);
    ++pages;
    for (const auto& r : p.runs) {
      CHECK(r.created_at_s < last_t);
      last_t = r.created_at_s;
      CHECK(r.inputs.is_null());
      seen.push_back(r.key);
    }
    if (!p.next) break;
    all.after = p.next;
  }
  CHECK(pages == 6);
  CHECK(seen.size() == static_cast<size_t>(n));
  CHECK(std::set<std::string>(seen.begin(), seen.end()).size() == static_cast<size_t>(n));
  RunQuery off;
  off.limit = 3;
  off.offset = 37;
  auto tail = store.query(off);
  CHECK(tail.runs.size() == 3);
  CHECK_FALSE(tail.next);

  CHECK_THROWS_WITH(parse_param_range("pairs.a-b.mu=0.5:0.2"), Catch::Contains("min must be <= max"));
  CHECK_THROWS_WITH(parse_param_range("pairs..mu=0:1"), Catch::Contains("param"));
  CHECK_THROWS_WITH(parse_param_range("mu"), Catch::Contains("dotted.field=min:max"));
  RunQuery bad_limit;
  bad_limit.limit = 0;
  CHECK_THROWS_WITH(store.query(bad_limit), Catch::Contains("limit"));
  RunQuery bad_cursor;
  bad_cursor.after = "garbage";
  CHECK_THROWS_WITH(store.query(bad_cursor), Catch::Contains("after"));
}

TEST_CASE("CSV export writes the chosen flattened inputs and results of a query") {
  Database db(":memory:");
  RunStore store(db);
  for (int i = 0; i < 6; ++i) {
    json results = {{"angle_of_repose_deg", 30.0 + i}, {"note", i == 2 ? "dense, \"packed\"" : "ok"}};
    REQUIRE(store.insert(friction_canonical(i, 0.1 * (i + 1)), results, 2.0));
  }
  RunQuery q;
  q.experiment = "repose";  // i = 0, 2, 4
  std::ostringstream out;
  CsvColumns cols{{"pairs.regolith-regolith.sliding_friction", "seed"}, {"angle_of_repose_deg", "note"}};
  CHECK(export_csv(store, q, cols, out) == 3);
  std::istringstream in(out.str());
  std::string line;
  std::getline(in, line);
  CHECK(split_csv_line(line) ==
        std::vector<std::string>{"key", "experiment", "simulant", "engine_version", "seed", "fidelity", "created_at",
                                 "wall_s", "inputs.pairs.regolith-regolith.sliding_friction", "inputs.seed",
                                 "results.angle_of_repose_deg", "results.note"});
  int rows = 0;
  std::set<int> seeds;
  while (std::getline(in, line)) {
    auto cells = split_csv_line(line);
    REQUIRE(cells.size() == 12);
    int seed = std::stoi(cells[4]);
    seeds.insert(seed);
    CHECK(cells[0] == run_key(friction_canonical(seed, 0.1 * (seed + 1))));
    CHECK(cells[1] == "repose");
    CHECK(std::stod(cells[8]) == Approx(0.1 * (seed + 1)).epsilon(1e-15));
    CHECK(std::stod(cells[10]) == Approx(30.0 + seed).epsilon(1e-15));
    CHECK(cells[11] == (seed == 2 ? "dense, \"packed\"" : "ok"));
    ++rows;
  }
  CHECK(rows == 3);
  CHECK(seeds == std::set<int>{0, 2, 4});

  // Without chosen fields every scalar leaf becomes a column; max_rows caps the export.
  std::ostringstream all;
  CHECK(export_csv(store, RunQuery{}, CsvColumns{}, all, 4) == 4);
  std::string header = all.str().substr(0, all.str().find('\n'));
  CHECK_THAT(header, Catch::Contains("inputs.pairs.regolith-steel.sliding_friction"));
  CHECK_THAT(header, Catch::Contains("inputs.particles.radii_m"));
  CHECK_THAT(header, Catch::Contains("results.angle_of_repose_deg"));
}
