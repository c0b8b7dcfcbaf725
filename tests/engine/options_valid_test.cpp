// The engine's option checks (issue #17, in the spirit of Ceres' Solver::Options::IsValid): settings
// that used to be clamped or run silently are refused with the reason.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>

#include "engine/config/config_reader.hpp"
#include "engine/experiments/experiment.hpp"
#include "engine/experiments/stage_runner.hpp"
#include "engine/walls/mesh_builders.hpp"
#include "tests/engine/test_systems.hpp"

using namespace regocal;

namespace {

SystemSettings good_settings() {
  SystemSettings s;
  s.time_step_s = 1e-6;
  return s;
}

std::string why_invalid(const SystemSettings& s) {
  std::string why;
  return s.is_valid(&why) ? "" : why;
}

std::string why_invalid(const StageSpec& s) {
  std::string why;
  return s.is_valid(&why) ? "" : why;
}

}  // namespace

TEST_CASE("SystemSettings::is_valid names what the integrator cannot run with", "[system][options]") {
  CHECK(why_invalid(good_settings()).empty());
  CHECK(good_settings().is_valid(nullptr));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  SystemSettings s = good_settings();
  s.time_step_s = 0;
  CHECK_THAT(why_invalid(s), Catch::Contains("time step"));
  s = good_settings();
  s.time_step_s = nan;
  CHECK_THAT(why_invalid(s), Catch::Contains("time step"));
  s = good_settings();
  s.skin_m = -1e-4;
  CHECK_THAT(why_invalid(s), Catch::Contains("skin_m"));
  s = good_settings();
  s.max_overlap_fraction = 0;
  CHECK_THAT(why_invalid(s), Catch::Contains("max_overlap_fraction"));
  s = good_settings();
  s.max_speed_m_s = -1;
  CHECK_THAT(why_invalid(s), Catch::Contains("max_speed_m_s"));
  s = good_settings();
  s.threads = 0;
  CHECK_THAT(why_invalid(s), Catch::Contains("threads"));
  s = good_settings();
  s.gravity_m_s2 = {0, 0, nan};
  CHECK_THAT(why_invalid(s), Catch::Contains("gravity"));
  s = good_settings();
  s.time_step_s = 0;
  test::PairProps pp;
  CHECK_THROWS_AS(System(test::one_material_table(1e7, 0.25, 2500, pp), s), ConfigError);
}

TEST_CASE("MeshWall::is_valid refuses load control without a mass", "[system][options]") {
  MeshWall w;
  w.mesh = make_plate({0, 0, 0}, 0.01, 0.01, 2, 2, true, "pin");
  CHECK(w.is_valid(nullptr));  // no load control: nothing to check
  w.load_controlled = true;
  std::string why;
  CHECK_FALSE(w.is_valid(&why));
  CHECK_THAT(why, Catch::Contains("mass_kg"));
  w.mass_kg = 1e-3;
  w.dashpot_N_s_m = -1;
  CHECK_FALSE(w.is_valid(&why));
  CHECK_THAT(why, Catch::Contains("dashpot"));
  w.dashpot_N_s_m = 10;
  CHECK(w.is_valid(nullptr));

  test::PairProps pp;
  System sys(test::one_material_table(1e7, 0.25, 2500, pp), test::settings_for(1e-3, 1e7, 0.25, 2500, 0.2));
  MeshWall massless = w;
  massless.mass_kg = 0;
  CHECK_THROWS_WITH(sys.add_mesh(massless), Catch::Contains("mesh wall 'pin'") && Catch::Contains("mass_kg"));
  CHECK(sys.add_mesh(w) == 0);
}

TEST_CASE("StageSpec::is_valid and the shared stage shapes", "[stage][options]") {
  const StageSpec settle = settling_stage("settle", 0.05, 1.0, 1e-9, [] { return 0.0; }, 0.0, 0.5);
  CHECK(why_invalid(settle).empty());
  CHECK(settle.min_time_s == 0.05);
  CHECK(settle.max_time_s == 1.0);
  CHECK(settle.threshold == 1e-9);
  CHECK(settle.check_every_s == kDefaultStageCheckInterval_s);
  CHECK(settle.progress_end == 0.5);
  const StageSpec until = until_stage("lift", 2.0, [] { return true; }, 0.002, 0.25, 0.75);
  CHECK(why_invalid(until).empty());
  CHECK(until.check_every_s == 0.002);
  CHECK(until.min_time_s == 0.0);
  CHECK_FALSE(until.value);

  StageSpec s = settle;
  s.name.clear();
  CHECK_THAT(why_invalid(s), Catch::Contains("name"));
  s = settle;
  s.max_time_s = 0;  // used to be run silently as one step
  CHECK_THAT(why_invalid(s), Catch::Contains("max_time_s"));
  s = settle;
  s.check_every_s = 0;
  CHECK_THAT(why_invalid(s), Catch::Contains("check_every_s"));
  s = settle;
  s.progress_begin = 0.8;
  CHECK_THAT(why_invalid(s), Catch::Contains("progress"));
  s = settle;
  s.value = nullptr;
  CHECK_THAT(why_invalid(s), Catch::Contains("criterion"));

  test::PairProps pp;
  System sys(test::one_material_table(1e7, 0.25, 2500, pp), test::settings_for(1e-3, 1e7, 0.25, 2500, 0.2));
  s = settle;
  s.max_time_s = -1;
  CHECK_THROWS_WITH(run_stage(sys, s, RunContext{}, 0.1), Catch::Contains("stage 'settle'") && Catch::Contains("max_time_s"));
}

TEST_CASE("repose: gravity comes from the config and must point down", "[repose][options]") {
  json c = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/repose_quick.json");
  // The Moon's gravity is a valid repose config (the fill's free-fall time follows it).
  c["gravity_m_s2"] = json::array({0.0, 0.0, -1.62});
  CHECK_NOTHROW(canonical_form(c));
  for (const json& g : {json::array({0.0, 0.0, 0.0}), json::array({0.0, 0.0, 9.81}), json::array({9.81, 0.0, 0.0})}) {
    c["gravity_m_s2"] = g;
    try {
      canonical_form(c);
      FAIL("gravity " << g.dump() << " was accepted");
    } catch (const ConfigError& e) {
      CHECK(e.field() == "gravity_m_s2");
      CHECK_THAT(e.what(), Catch::Contains("point down"));
    }
  }
}
