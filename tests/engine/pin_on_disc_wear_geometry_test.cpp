// wear.deform_mesh = false: the pin books the Archard volume (eq. 2.41, dV = k dW_t) per triangle
// but its vertices do not recede, so the trajectory, and with it the shear work, is independent of
// k, and every wear output is exactly linear in k. With the default (true) the worn face changes
// the contacts (DEM is chaotic), and a run at k and one at 10 k are different realisations.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/experiments/experiment.hpp"
#include "tests/engine/pin_on_disc_tiny_config.hpp"

using namespace regocal;

namespace {

// The tiny slice of pin_on_disc_experiment_test (d = 0.8 mm, 3 mm pin), slid 4 mm, face rigid.
json rigid_pin_config(double k_m3_J) {
  json c = test::rigid_tiny_pin_on_disc_config();
  c["wear"]["volume_per_shear_work_m3_J"] = k_m3_J;
  return c;
}

json run(const json& config) { return test::run_on_one_thread(config); }

}  // namespace

TEST_CASE("pin_on_disc: with wear.deform_mesh false the shear work does not depend on k and wear is exactly linear in k",
          "[pin_on_disc][wear]") {
  const json a = run(rigid_pin_config(1.3e-12));
  const json b = run(rigid_pin_config(1.3e-11));
  CHECK_FALSE(a["wear_deforms_mesh"].get<bool>());
  // The same trajectory: identical shear work (bitwise, the wear never enters the dynamics).
  REQUIRE(a["shear_work_J"].get<double>() > 0);
  CHECK(a["shear_work_J"].get<double>() == b["shear_work_J"].get<double>());
  CHECK(a["steps"] == b["steps"]);
  CHECK(a["shear_work_rate_J_per_m"]["full_pin"].get<double>() == b["shear_work_rate_J_per_m"]["full_pin"].get<double>());
  // Volume, depth and predicted mass change in ratio 10 to rounding (1e-9 relative).
  for (const char* key : {"wear_volume_m3", "wear_volume_face_m3", "wear_depth_mean_m", "wear_depth_max_m"}) {
    CAPTURE(key);
    REQUIRE(a[key].get<double>() > 0);
    CHECK(std::abs(b[key].get<double>() / a[key].get<double>() - 10.0) < 1e-9);
  }
  const double r30a = a["predicted_mass_change_g"]["R30"].get<double>(), r30b = b["predicted_mass_change_g"]["R30"].get<double>();
  REQUIRE(r30a < 0);
  CHECK(std::abs(r30b / r30a - 10.0) < 1e-9);
  // The face did not move: every triangle keeps its reference normal.
  CHECK(b["pin_min_normal_alignment"].get<double>() == Approx(1.0).margin(1e-12));
  // The default still deforms the mesh (today's behaviour): a worn face tilts some normals.
  json d = rigid_pin_config(1.3e-12);
  d["wear"].erase("deform_mesh");
  const json w = run(d);
  CHECK(w["wear_deforms_mesh"].get<bool>());
  CHECK(w["pin_min_normal_alignment"].get<double>() < 1.0 - 1e-12);
}
