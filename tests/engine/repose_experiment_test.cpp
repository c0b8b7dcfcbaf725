// The cylinder-lift repose experiment, end to end. To keep the suite short these runs use the quick
// geometry scaled down: a 14 mm x 14 mm tube of 2 mm grains (~300 particles; 18 mm x 18 mm, ~600, for
// the friction trend), lifted at the lab's 0.01 m/s with a frictionless wall as in the seed. The physics
// asserted (angle rises with friction and rolling resistance; no friction, no heap) does not need
// the full 20 x 30 mm column; docs/repose.md has the full-size numbers.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/config/config_reader.hpp"
#include "engine/experiments/experiment.hpp"
#include "tests/support/small_heap.hpp"

using namespace regocal;

namespace {

// Rolling resistance mu_r acts between grains and on the plate. Without it (mu_r = 0) spheres on a
// flat plate roll away whatever their sliding friction (measured: at mu = 0.3 fewer than 10 % of the
// grains stay on a 50 mm plate), so the friction test keeps the seed-like mu_r = 0.1.
json small_config(double mu, double mu_r, double plate_mu = 0.5) {
  json c = test::small_heap_config();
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
  ctx.threads = 1;  // a few hundred grains: a second thread only adds barriers (results are thread-independent)
  return run_experiment(config, ctx);
}

}  // namespace

TEST_CASE("repose: the angle rises with sliding friction and with rolling resistance", "[repose][slow]") {
  // Heaps of a few hundred grains scatter between insertion seeds: measured on the 14 mm tube at
  // mu 0.7, h/r 2.9, 9.4, 6.3, 8.4 deg for seeds 1-4, so one heap per point cannot carry a trend
  // (a rounding-level change of the rolling law flipped it once). The trend is therefore asserted
  // on the mean of 3 seeds of an 18 mm x 18 mm tube (~600 grains; measured means 2.7 / 9.3 / 11.5
  // deg at mu 0.1 / 0.3 / 0.7 and 22.3 deg at mu 0.3 with mu_r 0.3, seed sd 0.2-5 deg), with
  // margins of about 2.5 standard errors of the measured differences.
  auto mean_h_over_r = [](double mu, double mu_r) {
    double sum = 0;
    for (int seed = 1; seed <= 3; ++seed) {
      json c = small_config(mu, mu_r);
      c["seed"] = seed;
      c["cylinder"]["inner_diameter_m"] = 0.018;
      c["cylinder"]["height_m"] = 0.018;
      c["plate"]["radius_m"] = 0.04;
      const json r = run(c);
      REQUIRE(r["stages"].size() == 3);
      REQUIRE(r["stages"][1]["criterion_met"].get<bool>());  // the tube cleared the heap
      // Everything inserted is accounted for: kept + lost + struck off.
      REQUIRE(r["particles_kept"].get<long>() + r["particles_lost"].get<long>() + r["particles_struck_off"].get<long>() ==
              r["particles_inserted"].get<long>());
      REQUIRE(r["heap"]["x_m"].size() == r["particles_kept"].get<size_t>());
      sum += h_over_r(r);
    }
    return sum / 3;
  };
  const double lo = mean_h_over_r(0.1, 0.1), mid = mean_h_over_r(0.3, 0.1), hi = mean_h_over_r(0.7, 0.1);
  const double rolling = mean_h_over_r(0.3, 0.3);
  INFO("mean h/r over seeds 1-3: mu 0.1 -> " << lo << ", 0.3 -> " << mid << ", 0.7 -> " << hi
                                             << " (mu_r 0.1), 0.3 with mu_r 0.3 -> " << rolling);
  REQUIRE(mid > lo + 3.0);
  REQUIRE(hi > mid + 1.0);
  REQUIRE(rolling > mid + 3.0);
  // A heap that stands: between the frictionless limit and the steepest sphere piles (~40 deg).
  REQUIRE(hi < 45.0);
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
  // Every lab read-out is a result field with its unit; the whole-surface cone beside them.
  for (const char* op : {"h_over_r", "bottom", "top", "side_left", "side_right", "surface_cone"}) {
    CAPTURE(op);
    REQUIRE(a["angles_deg"].contains(op));
    CHECK(std::isfinite(a["angles_deg"][op].get<double>()));
  }
  // The poured column's bulk density (Tables 3.3, 3.4): solid fraction x grain density. A random
  // packing of equal spheres is at most 0.64 (dense); in a tube only 7 grains across the looser wall
  // layer takes it well below loose bulk packing (0.49 here; 0.55-0.57 at 10-15 grains across).
  const double phi = a["column_packing_fraction"].get<double>();
  CHECK(phi > 0.45);
  CHECK(phi < 0.64);
  CHECK(a["column_bulk_density_kg_m3"].get<double>() == Approx(phi * 2166.67).epsilon(1e-12));
}
