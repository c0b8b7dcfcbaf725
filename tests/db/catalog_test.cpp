#include <catch2/catch.hpp>

#include "db/measurement_store.hpp"
#include "db/simulant_store.hpp"

using namespace regocal;

TEST_CASE("simulants round-trip and names are validated") {
  Database db(":memory:");
  SimulantStore sims(db);
  json data = {{"particle_density_kg_m3", 2900.0}, {"d50_m", 9.0e-5}};
  sims.add("LHS-1", data, "Exolith data sheet");
  sims.add("JSC-1A", json{{"particle_density_kg_m3", 2920.0}}, "");
  auto s = sims.get("LHS-1");
  REQUIRE(s);
  CHECK(s->data["particle_density_kg_m3"].get<double>() == Approx(2900.0).epsilon(1e-15));
  CHECK(s->source == "Exolith data sheet");
  auto all = sims.list();
  REQUIRE(all.size() == 2);
  CHECK(all[0].name == "JSC-1A");
  CHECK_FALSE(sims.get("MLS-1"));
  try {
    sims.add("LHS-1", data, "");
    FAIL("duplicate accepted");
  } catch (const ConfigError& e) {
    CHECK(e.field() == "name");
    CHECK_THAT(e.what(), Catch::Contains("already exists"));
  }
  CHECK_THROWS_WITH(sims.add("bad name", data, ""), Catch::Contains("A-Z a-z 0-9"));
  CHECK_THROWS_WITH(sims.add("X", json::array(), ""), Catch::Contains("data"));
}

TEST_CASE("measurements store datasets, refuse unknown simulants and add lists atomically") {
  Database db(":memory:");
  SimulantStore(db).add("LHS-1", json::object(), "");
  MeasurementStore ms(db);
  Measurement m;
  m.dataset = "repose-2023";
  m.simulant = "LHS-1";
  m.observable = "angle_of_repose";
  m.conditions = {{"funnel_height_m", 0.1}};
  m.value = 37.5;
  m.uncertainty = 1.2;
  m.unit = "deg";
  m.source = "table 4.2";
  auto id = ms.add(m);
  auto got = ms.get(id);
  REQUIRE(got);
  CHECK(got->value == Approx(37.5).epsilon(1e-15));
  CHECK(got->uncertainty == std::optional<double>(1.2));
  CHECK(got->conditions["funnel_height_m"].get<double>() == Approx(0.1));
  CHECK(got->unit == "deg");

  Measurement unknown = m;
  unknown.simulant = "MLS-1";
  try {
    ms.add(unknown);
    FAIL("unknown simulant accepted");
  } catch (const ConfigError& e) {
    CHECK(e.field() == "simulant");
  }

  Measurement second = m;
  second.dataset = "density";
  second.observable = "bulk_density";
  second.value = 1560.0;
  second.unit = "kg_m3";
  second.uncertainty.reset();
  Measurement broken = second;
  broken.uncertainty = -3.0;
  CHECK_THROWS_WITH(ms.add_all({second, broken}), Catch::Contains("uncertainty"));
  CHECK(ms.list().size() == 1);  // nothing of the failed list was kept
  auto ids = ms.add_all({second, second});
  CHECK(ids.size() == 2);
  MeasurementQuery q;
  q.dataset = "density";
  auto dens = ms.list(q);
  REQUIRE(dens.size() == 2);
  CHECK_FALSE(dens[0].uncertainty);
  CHECK(dens[0].value == Approx(1560.0));
  CHECK(ms.datasets() == std::vector<std::string>{"density", "repose-2023"});
  Measurement no_unit = m;
  no_unit.unit = "";
  CHECK_THROWS_WITH(ms.add(no_unit), Catch::Contains("unit"));
}
