// Where the pin's friction work goes (issue #13 item 5): the wear law counts the work done at the
// pin's contacts by sliding and, with wear.count_rolling_work (default), by rolling resistance;
// friction_work_fraction = wear work / (cof x F_n x distance) is in (0, 1]; and the lab-comparable
// fields (cof run-in peak, mass change between runs, wear displacement at the lab's run lengths).
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/config/config_reader.hpp"
#include "engine/experiments/experiment.hpp"
#include "tests/engine/pin_on_disc_tiny_config.hpp"

using namespace regocal;

namespace {

json tiny(bool count_rolling) {
  json c = test::rigid_tiny_pin_on_disc_config();  // the same trajectory with and without counting rolling work
  c["wear"]["count_rolling_work"] = count_rolling;
  return c;
}

json run(const json& config) { return test::run_on_one_thread(config); }

}  // namespace

TEST_CASE("pin_on_disc: rolling work is counted by the wear law when asked, and the work fractions add up",
          "[pin_on_disc][wear]") {
  const json with = run(tiny(true)), without = run(tiny(false));
  CHECK(with["wear_counts_rolling_work"].get<bool>());
  CHECK_FALSE(without["wear_counts_rolling_work"].get<bool>());
  // Wear does not feed back (rigid face): the same contacts do the same sliding and rolling work.
  const double w_t = with["shear_work_J"].get<double>(), w_r = with["rolling_work_J"].get<double>();
  REQUIRE(w_t > 0);
  REQUIRE(w_r > 0);
  CHECK(w_t == without["shear_work_J"].get<double>());
  CHECK(w_r == without["rolling_work_J"].get<double>());
  // The wear volume counts (W_t + W_r) with the option and W_t without it.
  CHECK(with["wear_volume_m3"].get<double>() / without["wear_volume_m3"].get<double>() ==
        Approx((w_t + w_r) / w_t).epsilon(1e-9));
  for (const json* r : {&with, &without}) {
    const json& f = (*r)["work_fractions"];
    const double fraction = (*r)["friction_work_fraction"].get<double>();
    INFO(f.dump());
    CHECK(fraction > 0);
    CHECK(fraction <= 1.0);
    CHECK(f["sliding"].get<double>() > 0);
    CHECK(f["rolling"].get<double>() > 0);
    // The friction work rate is cof_steady x the mean normal force on the slice.
    CHECK(f["friction_work_rate_J_per_m"].get<double>() ==
          Approx((*r)["cof_steady"].get<double>() * (*r)["mean_normal_stress_Pa"].get<double>() *
                 (*r)["slice_face_area_m2"].get<double>())
              .epsilon(1e-9));
  }
  // With rolling counted the wear work is sliding + rolling; without, sliding alone.
  const json& fw = with["work_fractions"];
  CHECK(fw["wear_work"].get<double>() == Approx(fw["sliding"].get<double>() + fw["rolling"].get<double>()).epsilon(1e-9));
  CHECK(without["work_fractions"]["wear_work"].get<double>() == Approx(without["work_fractions"]["sliding"].get<double>()).epsilon(1e-12));
}

TEST_CASE("pin_on_disc: cof peak, mass change between runs and wear displacement at the lab's run lengths",
          "[pin_on_disc]") {
  const json r = run(tiny(true));
  const json& peak = r["cof_peak"];
  CHECK(peak["value"].get<double>() >= r["cof_steady"].get<double>());
  CHECK(peak["sliding_distance_m"].get<double>() > 0);
  CHECK(peak["sliding_distance_m"].get<double>() <= r["sliding_distance_m"].get<double>() + 1e-12);
  const json& p = r["predicted_mass_change_g"];
  const json& between = r["predicted_mass_change_between_runs_g"];
  CHECK(between["R15_R30"].get<double>() == Approx(p["R30"].get<double>() - p["R15"].get<double>()).epsilon(1e-12));
  CHECK(between["R2_R6"].get<double>() == Approx(p["R6"].get<double>() - p["R2"].get<double>()).epsilon(1e-12));
  CHECK(r["measured_mass_change_between_runs_g"]["R15_R30"].get<double>() == Approx(-0.014).epsilon(1e-12));
  // Wear moves the pin towards the disc in proportion to the distance: 180 m / 12 m = 15.
  const json& d = r["predicted_wear_displacement_m"];
  REQUIRE(d["R2"].get<double>() > 0);
  CHECK(d["R30"].get<double>() / d["R2"].get<double>() == Approx(15.0).epsilon(1e-12));
  // Mass and displacement come from one volume: m = rho A d (PTFE 2100 kg/m^3, 8 x 8 mm pin).
  CHECK(-p["R30"].get<double>() == Approx(1000.0 * 2100.0 * r["full_face_area_m2"].get<double>() * d["R30"].get<double>()).epsilon(1e-9));
}

TEST_CASE("pin_on_disc: every shipped pin config keeps the face rigid and counts rolling work, so wear is linear in k",
          "[pin_on_disc][config]") {
  for (const char* name : {"pin_on_disc_quick.json", "pin_on_disc_standard.json", "pin_on_disc_lms1_quick.json"}) {
    CAPTURE(name);
    const json c = canonical_form(load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/" + name));
    CHECK(c["wear"]["deform_mesh"] == false);
    CHECK(c["wear"]["count_rolling_work"] == true);
  }
}
