// The pin_on_disc experiment end to end on a tiny slice (coarse particles d = 0.8 mm, a 3 mm pin,
// a thin layer that reaches its steady monolayer after ~3 mm of the 8 mm of sliding): the pin carries the applied pressure in steady state, its worn face stays
// non-inverted, the same seed gives the same numbers, depth is proportional to k, and bad
// configs are refused naming the field.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/experiments/experiment.hpp"
#include "tests/engine/pin_on_disc_tiny_config.hpp"

using namespace regocal;

namespace {

json tiny_config() { return test::tiny_pin_on_disc_config(); }

json run_tiny(json config, int threads = 1) {
  RunContext ctx;
  ctx.threads = threads;
  return run_experiment(config, ctx);
}

}  // namespace

TEST_CASE("pin_on_disc: steady normal stress on the pin equals the applied pressure; face non-inverted", "[pin_on_disc]") {
  const json r = run_tiny(tiny_config());
  REQUIRE(r["sliding_distance_m"].get<double>() == Approx(0.008).epsilon(0.01));
  REQUIRE(r["mean_normal_stress_Pa"].get<double>() == Approx(2e5).epsilon(0.05));
  REQUIRE(r["particles_in_contact"].get<double>() >= 2);
  // Friction on the pin in the steady part: |F_x| / F_z between the pin-particle limit 0.5 and 0.
  REQUIRE(r["cof_steady"].get<double>() > 0.05);
  REQUIRE(r["cof_steady"].get<double>() < 0.5);
  REQUIRE(r["shear_work_J"].get<double>() > 0);
  // Accelerated wear moved the face, but no triangle flipped.
  REQUIRE(r["wear_depth_max_m"].get<double>() > 0);
  REQUIRE(r["pin_mesh_non_inverted"].get<bool>());
  REQUIRE(r["pin_min_normal_alignment"].get<double>() > 0.99);
  // The volume is k_run times the accumulated wear work (eq. 2.41): sliding shear work plus the
  // rolling-resistance work (wear.count_rolling_work, default on).
  REQUIRE(r["wear_counts_rolling_work"].get<bool>());
  REQUIRE(r["wear_volume_m3"].get<double>() ==
          Approx(r["wear_coefficient_m3_J"].get<double>() * (r["shear_work_J"].get<double>() + r["rolling_work_J"].get<double>()))
              .epsilon(1e-9));
  // Extrapolation: the mass change scales with the run distance and is a loss.
  const json& p = r["predicted_mass_change_g"];
  REQUIRE(p["R30"].get<double>() < 0);
  REQUIRE(p["R30"].get<double>() / p["R2"].get<double>() == Approx(15.0).epsilon(1e-9));
  REQUIRE(r["time_series"]["cof"].size() == r["time_series"]["sliding_distance_m"].size());
}

TEST_CASE("pin_on_disc: the same seed gives the same result, bitwise", "[pin_on_disc]") {
  json c = tiny_config();
  c["settle"]["max_time_s"] = 0.03;
  c["slide"]["distance_m"] = 0.002;
  c["slide"]["sample_interval_m"] = 0.0001;
  const json a = run_tiny(c, 1), b = run_tiny(c, 1);  // thread independence: tests/engine/determinism_test.cpp
  for (const char* key : {"cof_steady", "shear_work_J", "wear_volume_m3", "wear_depth_mean_m", "pin_displacement_m",
                          "mean_normal_stress_Pa"})
    REQUIRE(a[key].get<double>() == b[key].get<double>());
  REQUIRE(a["steps"] == b["steps"]);
  c["seed"] = 4;
  const json d = run_tiny(c, 1);
  REQUIRE(d["shear_work_J"].get<double>() != a["shear_work_J"].get<double>());
}

TEST_CASE("pin_on_disc: wear depth is proportional to k over four decades (issue point 5)", "[pin_on_disc]") {
  std::vector<double> ks = {1e-13, 1e-12, 1e-11, 1e-10, 1e-9}, depths;
  for (double k : ks) {
    json c = tiny_config();
    c["slide"]["distance_m"] = 0.004;
    c["wear"]["volume_per_shear_work_m3_J"] = k;
    c["wear"]["acceleration_factor"] = 1.0;
    depths.push_back(run_tiny(c)["wear_depth_mean_m"].get<double>());
  }
  // Least squares through the origin d = c k, and R^2 of that fit.
  double skd = 0, skk = 0, mean = 0;
  for (std::size_t i = 0; i < ks.size(); ++i) skd += ks[i] * depths[i], skk += ks[i] * ks[i], mean += depths[i];
  mean /= ks.size();
  const double slope = skd / skk;
  double ss_res = 0, ss_tot = 0;
  for (std::size_t i = 0; i < ks.size(); ++i) {
    ss_res += std::pow(depths[i] - slope * ks[i], 2);
    ss_tot += std::pow(depths[i] - mean, 2);
  }
  REQUIRE(slope > 0);
  REQUIRE(1 - ss_res / ss_tot > 0.999);
  // depth / k is the same at every k (the small-k runs are not masked by the large-k point) to the
  // scatter of the run itself: a worn face perturbs the trajectories (DEM is chaotic), which moved
  // the shear work by 2.6% between k = 1e-13 and 1e-9 here; a broken k-scaling would be off by decades.
  for (std::size_t i = 0; i < ks.size(); ++i) {
    CAPTURE(ks[i], depths[i] / ks[i], slope);
    REQUIRE(depths[i] / ks[i] == Approx(slope).epsilon(0.1));
  }
}

TEST_CASE("pin_on_disc: bad configs are refused naming the field", "[pin_on_disc]") {
  json c = tiny_config();
  c["pin"]["pressure_Pa"] = 5e7;
  REQUIRE_THROWS_WITH(canonical_form(c), Catch::Contains("pin.pressure_Pa"));
  c = tiny_config();
  c["pairs"].erase("ptfe-steel");
  REQUIRE_THROWS_WITH(run_tiny(c), Catch::Contains("pairs.ptfe-steel"));
  c = tiny_config();
  c["particles"]["count"] = 100;
  REQUIRE_THROWS_WITH(canonical_form(c), Catch::Contains("particles.count"));
  c = tiny_config();
  c["wear"]["acceleration_factor"] = 0.5;
  REQUIRE_THROWS_WITH(canonical_form(c), Catch::Contains("wear.acceleration_factor"));
  c = tiny_config();
  c["lab"]["measured_mass_change_g"].erase("R15");
  REQUIRE_THROWS_WITH(canonical_form(c), Catch::Contains("lab.measured_mass_change_g.R15"));
  c = tiny_config();
  c["pin"]["slice_width_diamters"] = 3;  // a typo is not silently ignored
  REQUIRE_THROWS_WITH(canonical_form(c), Catch::Contains("pin.slice_width_diamters"));
  // Too few samples for the steady-state read-outs: refused at resolve time, before any simulation
  // (8 mm at 1.5 mm steps leaves 2.7 samples beyond half the distance).
  c = tiny_config();
  c["slide"]["sample_interval_m"] = 0.0015;
  REQUIRE_THROWS_WITH(canonical_form(c), Catch::Contains("slide.sample_interval_m") && Catch::Contains("need >= 4"));
}

TEST_CASE("pin_on_disc: shipped configs resolve and carry their simulant's measured mass changes", "[pin_on_disc][config]") {
  // The lab values written beside the prediction (result `measured_mass_change_g`) must be the ones
  // of the simulant sheet (configs/simulants/*.json, Tables 4.1 and 4.5): one source of truth.
  const std::string root = std::string(REGOCAL_SOURCE_DIR) + "/configs/";
  struct Shipped {
    const char* config;
    const char* sheet;
    const char* simulant;
  };
  for (const Shipped& s : {Shipped{"pin_on_disc_quick.json", "lhs1.json", "LHS-1"},
                           Shipped{"pin_on_disc_standard.json", "lhs1.json", "LHS-1"},
                           Shipped{"pin_on_disc_lms1_quick.json", "lms1.json", "LMS-1"}}) {
    INFO(s.config);
    const json c = load_json_file(root + "experiments/" + s.config);
    const json resolved = canonical_form(c);
    const json sheet = load_json_file(root + "simulants/" + s.sheet);
    CHECK(resolved["lab"]["simulant"] == s.simulant);
    CHECK(sheet["name"] == s.simulant);
    // The sheet's per-run mass-change measurements (format: docs/new_simulant.md).
    int runs = 0;
    for (const json& m : sheet["measurements"]) {
      if (m["operator"] != "mass_change") continue;
      ++runs;
      const std::string run = m["run"];
      CHECK(resolved["lab"]["measured_mass_change_g"][run].get<double>() == m["value"].get<double>());
    }
    CHECK(runs == 4);
    const json& distances = sheet["tests"]["pin_on_disc"]["run_distances_m"];
    CHECK(resolved["lab"]["run_distances_m"] == json({distances["R2"], distances["R6"], distances["R15"], distances["R30"]}));
  }
}

TEST_CASE("pin_on_disc: a lab run not measured is null in the lab record, anything else not a number is refused", "[pin_on_disc][config]") {
  json c = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/pin_on_disc_quick.json");
  c["lab"]["measured_mass_change_g"]["R2"] = nullptr;  // a simulant sheet without the R2 run
  const json resolved = canonical_form(c);
  CHECK(resolved["lab"]["measured_mass_change_g"]["R2"].is_null());
  CHECK(resolved["lab"]["measured_mass_change_g"]["R30"] == -0.016);
  c["lab"]["measured_mass_change_g"]["R2"] = "none";
  REQUIRE_THROWS_WITH(canonical_form(c), Catch::Contains("lab.measured_mass_change_g.R2"));
}
