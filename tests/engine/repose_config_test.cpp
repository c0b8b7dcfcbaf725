#include <catch2/catch.hpp>

#include "engine/config/config_reader.hpp"
#include "engine/experiments/experiment.hpp"

using namespace regocal;

namespace {

json quick() { return load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/repose_quick.json"); }

std::string field_of_error(const json& config) {
  try {
    canonical_form(config);
  } catch (const ConfigError& e) {
    return e.field();
  }
  return "";
}

}  // namespace

TEST_CASE("repose config: fidelity defaults, explicit overrides and the derived particle count", "[repose]") {
  json q = canonical_form(quick());
  REQUIRE(q["fidelity"] == "quick");
  REQUIRE(q["particles"]["size_distribution"]["radius_m"].get<double>() == Approx(0.8e-3));
  // 0.64 x (pi 10^2 x 30 mm^3) / (4/3 pi 0.8^3 mm^3) = 2812.5, rounded to 2813 inserted.
  REQUIRE(q["particles"]["count"].get<long>() == 2813);
  // KE threshold scaled with particle mass from 1e-9 J at 1 mm.
  REQUIRE(q["rest"]["kinetic_energy_per_particle_J"].get<double>() == Approx(1e-9 * 0.8 * 0.8 * 0.8));
  REQUIRE(q["cylinder"]["fill_height_m"].get<double>() == Approx(0.030));
  REQUIRE(q["lift"]["speed_m_s"].get<double>() == Approx(0.01));

  json s = quick();
  s["fidelity"] = "standard";
  json sr = canonical_form(s);
  REQUIRE(sr["particles"]["size_distribution"]["radius_m"].get<double>() == Approx(0.5e-3));
  // 1440 x (1 / 0.5)^3 = 11520: 20 grains across the 20 mm tube.
  REQUIRE(sr["particles"]["count"].get<long>() == 11520);
  REQUIRE(sr["rest"]["kinetic_energy_per_particle_J"].get<double>() == Approx(1e-9 * 0.5 * 0.5 * 0.5));

  json o = quick();
  o["fidelity"] = "standard";
  o["particles"]["size_distribution"] = {{"kind", "uniform"}, {"min_radius_m", 0.8e-3}, {"max_radius_m", 1.2e-3}};
  o["particles"]["count"] = 900;
  json orr = canonical_form(o);
  REQUIRE(orr["particles"]["size_distribution"]["kind"] == "uniform");  // replaced, not merged
  REQUIRE(!orr["particles"]["size_distribution"].contains("radius_m"));
  REQUIRE(orr["particles"]["count"].get<long>() == 900);
}

TEST_CASE("repose config: bad values are rejected with the field named", "[repose]") {
  json c = quick();
  c["lift"]["speed_m_s"] = -0.01;
  REQUIRE(field_of_error(c) == "lift.speed_m_s");
  c = quick();
  c["cylinder"]["fill_height_m"] = 0.05;  // above the 30 mm tube
  REQUIRE(field_of_error(c) == "cylinder.fill_height_m");
  c = quick();
  c["fidelity"] = "fast";
  REQUIRE(field_of_error(c) == "fidelity");
  c = quick();
  c["plate"]["material"] = "granite";
  REQUIRE(field_of_error(c) == "plate.material");
  c = quick();
  c["cylinder"]["inner_diameter_m"] = 0.004;  // fewer than 6 radii of 1 mm grains
  REQUIRE(field_of_error(c) == "cylinder.inner_diameter_m");
  c = quick();
  c["rest"]["kinetic_energy_per_particle_J"] = 0;
  REQUIRE(field_of_error(c) == "rest.kinetic_energy_per_particle_J");
  c = quick();
  c["lift"]["sped_m_s"] = 0.01;  // a typo is not silently ignored
  REQUIRE(field_of_error(c) == "lift.sped_m_s");
  c = quick();
  c["pairs"].erase("lhs1-steel_tube");
  REQUIRE(field_of_error(c).find("pairs") == 0);
}
