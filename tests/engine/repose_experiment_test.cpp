// The cylinder-lift repose experiment, end to end. To keep the suite short these runs use the quick
// geometry scaled down: a 14 mm x 14 mm tube of 2 mm grains (~300 particles), lifted at the lab's
// 0.01 m/s with a frictionless wall as in the seed. The physics
// asserted (angle rises with friction and rolling resistance; no friction, no heap) does not need
// the full 20 x 30 mm column; docs/repose.md has the full-size numbers.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/config/config_reader.hpp"
#include "engine/experiments/experiment.hpp"

using namespace regocal;

namespace {

// Rolling resistance mu_r acts between grains and on the plate. Without it (mu_r = 0) spheres on a
// flat plate roll away whatever their sliding friction (measured: at mu = 0.3 fewer than 10 % of the
// grains stay on a 50 mm plate), so the friction test keeps the seed-like mu_r = 0.1.
json small_config(double mu, double mu_r, double plate_mu = 0.5) {
  json c = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/repose_quick.json");
  c["cylinder"]["inner_diameter_m"] = 0.014;
  c["cylinder"]["height_m"] = 0.014;
  c["plate"]["radius_m"] = 0.035;
  c["lift"]["speed_m_s"] = 0.01;  // the lab speed: at 0.05 m/s the column spreads flat (docs/repose.md)
  c["fill"]["max_time_s"] = 1.0;
  c["rest"]["max_time_s"] = 1.0;
  c["output"]["interval_s"] = 10.0;
  auto& pp = c["pairs"]["lhs1-lhs1"];
  pp["sliding_friction"] = mu;
  pp["dynamic_friction"] = mu;
  pp["rolling_friction"] = mu_r;
  pp["surface_energy_J_m2"] = 0.0;
  c["pairs"]["lhs1-steel_plate"]["sliding_friction"] = plate_mu;
  c["pairs"]["lhs1-steel_plate"]["rolling_friction"] = mu_r;
  return c;
}

double h_over_r(const json& result) { return result.at("angles_deg").at("h_over_r").get<double>(); }

json run(const json& config) {
  RunContext ctx;
  ctx.threads = 2;
  return run_experiment(config, ctx);
}

}  // namespace

TEST_CASE("repose: the angle rises with sliding friction and with rolling resistance", "[repose][slow]") {
  const json lo = run(small_config(0.1, 0.1));
  const json mid = run(small_config(0.3, 0.1));
  const json hi = run(small_config(0.7, 0.1));
  const json rolling = run(small_config(0.3, 0.3));
  INFO("h/r: mu 0.1 -> " << h_over_r(lo) << ", 0.3 -> " << h_over_r(mid) << ", 0.7 -> " << h_over_r(hi)
                         << " (mu_r 0.1), 0.3 with mu_r 0.3 -> " << h_over_r(rolling));
  for (const json* r : {&lo, &mid, &hi, &rolling}) {
    REQUIRE((*r)["stages"].size() == 3);
    REQUIRE((*r)["stages"][1]["criterion_met"].get<bool>());  // the tube cleared the heap
    // Everything inserted is accounted for: kept + lost + struck off.
    REQUIRE((*r)["particles_kept"].get<long>() + (*r)["particles_lost"].get<long>() +
                (*r)["particles_struck_off"].get<long>() ==
            (*r)["particles_inserted"].get<long>());
    REQUIRE((*r)["heap"]["x_m"].size() == (*r)["particles_kept"].get<size_t>());
  }
  // Margins of ~2 deg: well above the seed-to-seed scatter (~0.3-1 deg) of such heaps.
  // These 14 mm heaps are only a few grains high: too low for the bottom/top band regressions
  // (valid may be false), but h/r, read from apex line, base level and base radius, is defined.
  for (const json* r : {&mid, &hi, &rolling}) REQUIRE((*r)["heap_height_m"].get<double>() > 0.002);
  REQUIRE(h_over_r(mid) > h_over_r(lo) + 2.0);
  REQUIRE(h_over_r(hi) > h_over_r(mid) + 2.0);
  REQUIRE(h_over_r(rolling) > h_over_r(mid) + 2.0);
  // A heap that stands: between the frictionless limit and the steepest sphere piles (~40 deg).
  REQUIRE(h_over_r(hi) < 45.0);
}

TEST_CASE("repose: without any friction the column spreads flat", "[repose][slow]") {
  const json r = run(small_config(0.0, 0.0, 0.0));
  INFO("h/r = " << h_over_r(r) << " deg, kept " << r["particles_kept"] << ", lost " << r["particles_lost"]);
  // Frictionless spheres on a frictionless plate cannot hold a slope: a monolayer-like puddle, many
  // grains run off the plate. The read-out may still find a (tiny) angle; it must be under 10 deg.
  if (r["valid"].get<bool>()) REQUIRE(h_over_r(r) < 10.0);
  REQUIRE(r["particles_lost"].get<long>() > 0);
}

TEST_CASE("repose: the same seed gives the same result, another seed a different heap", "[repose][slow]") {
  json c = small_config(0.5, 0.1);
  c["cylinder"]["height_m"] = 0.010;
  const json a = run(c);
  const json b = run(c);
  REQUIRE(a["heap"] == b["heap"]);
  REQUIRE(h_over_r(a) == h_over_r(b));
  REQUIRE(a["steps"] == b["steps"]);
  c["seed"] = 2;
  const json other = run(c);
  REQUIRE(other["heap"] != a["heap"]);
}
