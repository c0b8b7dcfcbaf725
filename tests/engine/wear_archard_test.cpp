// Archard wear: volume bookkeeping is exact, the surface recedes by that volume, closed meshes stay
// closed, and wear that is too fast for the mesh is refused.
#include <catch2/catch.hpp>

#include "engine/config/config_reader.hpp"
#include "engine/walls/mesh_builders.hpp"
#include "engine/wear/archard.hpp"

using namespace regocal;

namespace {
double area_share(const TriangleMesh& m, int v) {
  double s = 0;
  for (int t : m.triangles_of_vertex(v)) s += m.areas_m2[t] / 3.0;
  return s;
}
}  // namespace

TEST_CASE("shear-work Archard law: dV = C dW on one triangle of a plate", "[wear]") {
  // 10 mm x 10 mm plate in 1 mm cells; C = 1e-13 m^3/J (k = 1e-4 over H = 1e9 Pa, eq. 2.41).
  TriangleMesh plate = make_plate({0, 0, 0}, 0.01, 0.01, 10, 10, true, "disc");
  WearState state(plate);
  WearModel model;
  model.volume_per_shear_work_m3_J = 1e-13;
  const int t = 2 * (5 * 10 + 4);  // an interior triangle
  const double W = 2.5;            // J
  state.accumulate(t, 1.0, 0.01);
  state.accumulate(t, 1.5, 0.02);
  const auto before = plate.vertices;
  const double dv = apply_wear(plate, state, model);
  REQUIRE(dv == Approx(1e-13 * W).epsilon(1e-12));
  REQUIRE(state.wear_volume_m3[t] == Approx(1e-13 * W).epsilon(1e-12));
  REQUIRE(state.normal_impulse_N_s[t] == Approx(0.03).epsilon(1e-14));
  double moved_volume = 0;
  int moved = 0;
  for (int v = 0; v < plate.vertex_count(); ++v) {
    const Vec3 d = before[v] - plate.vertices[v];
    if (norm(d) > 0) ++moved;
    // Recession is straight down, into the plate.
    REQUIRE(std::abs(d.x) + std::abs(d.y) == 0.0);
    REQUIRE(d.z == Approx(state.vertex_depth_m[v]).margin(1e-20));
    moved_volume += state.vertex_depth_m[v] * area_share(plate, v);
  }
  REQUIRE(moved == 3);
  REQUIRE(moved_volume == Approx(1e-13 * W).epsilon(0.01));
  // Each of the 3 vertices gets V/3 over an area share of 6 triangles * 0.5 mm^2 / 3 = 1 mm^2.
  const int v0 = plate.triangles[t][0];
  REQUIRE(state.vertex_depth_m[v0] == Approx(1e-13 * W / 3.0 / 1e-6).epsilon(1e-9));
  // No new work: a second application removes nothing.
  REQUIRE(apply_wear(plate, state, model) == 0.0);
  WearSummary s = summarize_wear(plate, state, 1e-4);
  REQUIRE(s.total_volume_m3 == Approx(1e-13 * W).epsilon(1e-12));
  REQUIRE(s.worn_area_m2 == Approx(0.5e-6).epsilon(1e-9));
  REQUIRE(s.mean_depth_worn_m == Approx(1e-13 * W / 0.5e-6).epsilon(1e-9));
  REQUIRE(s.mean_depth_nominal_m == Approx(1e-13 * W / 1e-4).epsilon(1e-9));
}

TEST_CASE("force-velocity Archard law: V = k F v_R dt / H (eq. 3.16)", "[wear]") {
  TriangleMesh plate = make_plate({0, 0, 0}, 0.01, 0.01, 4, 4, true);
  WearState state(plate);
  WearModel model;
  model.law = WearLaw::ForceVelocity;
  model.archard_k = 2e-3;
  model.hardness_Pa = 2e9;
  // F = 3 N, v_R = 0.1 m/s, dt = 1e-5 s over 1000 steps: sum F v_R dt = 3e-3 J.
  for (int i = 0; i < 1000; ++i) state.accumulate(5, 0.0, 3.0 * 1e-5, 3.0 * 0.1 * 1e-5);
  const double dv = apply_wear(plate, state, model);
  REQUIRE(dv == Approx(2e-3 * 3e-3 / 2e9).epsilon(1e-12));
  REQUIRE(state.wear_volume_m3[5] == Approx(3e-15).epsilon(1e-12));
  // The shear-work law ignores F v_R dt.
  WearModel shear;
  shear.volume_per_shear_work_m3_J = 1e-12;
  state.accumulate(5, 0.0, 0.0, 1.0);
  REQUIRE(apply_wear(plate, state, shear) == 0.0);
}

TEST_CASE("worn closed box stays closed, non-inverted and loses the Archard volume", "[wear]") {
  // Outward normals: the box is the solid. Wear on faces, box edges and a corner triangle.
  TriangleMesh box = make_box({0, 0, 0}, {0.01, 0.01, 0.01}, 5, false, "block");
  WearState state(box);
  WearModel model;
  model.volume_per_shear_work_m3_J = 1e-12;
  const double v0 = box.enclosed_volume_m3();
  double removed = 0;
  for (int step = 0; step < 20; ++step) {
    for (int t = 0; t < box.triangle_count(); t += 7) state.accumulate(t, 0.05 * (1 + t % 3), 1e-4);
    removed += apply_wear(box, state, model);
  }
  std::string why;
  REQUIRE(mesh_is_closed_and_consistent(box, &why));
  const double lost = v0 - box.enclosed_volume_m3();
  REQUIRE(removed > 0);
  REQUIRE(lost > 0);
  // Geometric volume lost equals the Archard volume to first order (depths are ~1e-7 of 2 mm edges).
  REQUIRE(lost == Approx(removed).epsilon(0.01));
  WearSummary s = summarize_wear(box, state);
  REQUIRE(s.total_volume_m3 == Approx(removed).epsilon(1e-12));
  REQUIRE(s.max_vertex_depth_m > 0);
  REQUIRE(state.applications == 20);
}

TEST_CASE("wear too fast for the mesh is refused and leaves mesh and state unchanged", "[wear]") {
  TriangleMesh plate = make_plate({0, 0, 0}, 0.01, 0.01, 10, 10, true, "disc");
  WearState state(plate);
  WearModel model;
  model.volume_per_shear_work_m3_J = 1e-6;  // absurd: 1 cm^3 per J
  state.accumulate(37, 1.0, 0.1);
  const auto before = plate.vertices;
  REQUIRE_THROWS_WITH(apply_wear(plate, state, model),
                      Catch::Contains("triangle 37") && Catch::Contains("wear too fast"));
  for (int v = 0; v < plate.vertex_count(); ++v) REQUIRE(norm(plate.vertices[v] - before[v]) == 0.0);
  REQUIRE(state.wear_volume_m3[37] == 0.0);
  REQUIRE(state.applications == 0);
  // Just below the limit (0.2 of a 1 mm edge = 0.2 mm depth) it passes.
  model.volume_per_shear_work_m3_J = 0.19e-3 * 3 * 1e-6;  // depth = C W / 3 / 1 mm^2 = 0.19 mm
  REQUIRE(apply_wear(plate, state, model) > 0);
  REQUIRE(mesh_is_closed_and_consistent(plate) == false);  // an open plate, but not inverted:
  for (int t = 0; t < plate.triangle_count(); ++t) REQUIRE(dot(plate.normals[t], plate.reference_normals[t]) > 0);
}

TEST_CASE("wear inputs and model fields are validated with named errors", "[wear]") {
  TriangleMesh plate = make_plate({0, 0, 0}, 0.01, 0.01, 2, 2, true);
  WearState state(plate);
  REQUIRE_THROWS_AS(state.accumulate(8, 1.0, 0.0), std::out_of_range);
  REQUIRE_THROWS_WITH(state.accumulate(0, -1.0, 0.0), Catch::Contains("shear_work_J"));
  json cfg = {{"law", "force_velocity"}, {"archard_k", 1e-3}};
  FieldReader r(cfg, "walls.disc.wear", nullptr);
  REQUIRE_THROWS_WITH(read_wear_model(r), Catch::Contains("walls.disc.wear.hardness_Pa"));
  json ok = {{"law", "shear_work"}, {"volume_per_shear_work_m3_J", 3e-14}};
  WearModel m = read_wear_model(FieldReader(ok, "wear", nullptr));
  REQUIRE(m.law == WearLaw::ShearWork);
  REQUIRE(m.volume_per_shear_work_m3_J == 3e-14);
  REQUIRE(m.max_step_fraction_of_edge == 0.2);
  WearModel neg;
  neg.volume_per_shear_work_m3_J = -1;
  REQUIRE_THROWS_AS(apply_wear(plate, state, neg), ConfigError);
}

TEST_CASE("shear-work law with count_rolling_work: dV = C (dW_t + dW_roll); without it dV = C dW_t", "[wear]") {
  TriangleMesh plate = make_plate({0, 0, 0}, 0.01, 0.01, 10, 10, true, "disc");
  for (bool count : {true, false}) {
    TriangleMesh m = plate;
    WearState state(m);
    WearModel model;
    model.volume_per_shear_work_m3_J = 1e-13;
    model.count_rolling_work = count;
    const int t = 2 * (5 * 10 + 4);
    state.accumulate(t, 1.0, 0.01, 0.0, 3.0);  // 1 J sliding, 3 J rolling
    const double dv = apply_wear(m, state, model);
    CAPTURE(count);
    CHECK(dv == Approx(1e-13 * (count ? 4.0 : 1.0)).epsilon(1e-12));
    CHECK(state.rolling_work_J[t] == 3.0);
    // A second application books only the work done since the first.
    state.accumulate(t, 0.5, 0.0, 0.0, 0.5);
    CHECK(apply_wear(m, state, model) == Approx(1e-13 * (count ? 1.0 : 0.5)).epsilon(1e-12));
  }
  // The config field, default true, and a negative rolling work refused.
  json cfg = {{"law", "shear_work"}, {"volume_per_shear_work_m3_J", 1e-12}};
  CHECK(read_wear_model(FieldReader(cfg, "wear", nullptr)).count_rolling_work);
  cfg["count_rolling_work"] = false;
  CHECK_FALSE(read_wear_model(FieldReader(cfg, "wear", nullptr)).count_rolling_work);
  WearState s(plate);
  CHECK_THROWS_AS(s.accumulate(0, 1.0, 0.0, 0.0, -1.0), std::invalid_argument);
}
