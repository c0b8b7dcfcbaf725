// The wear bookkeeping of the pin-on-disc experiment on a case with a closed-form answer: one
// sphere pressed by a load-controlled, wear-enabled plate (the pin) onto a disc whose friction and
// rolling resistance keep it in place while the plate slides over it. Then every step the contact slides at v with
// |F_t| = mu F, so the shear work is W = mu F L (L = v t) and the Archard volume is V = k W
// (seed eq. 2.41); the wear lies on the triangles along the track. Also: the pin mesh builder and
// a worn pin face staying non-inverted.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/experiments/pin_on_disc_mesh.hpp"
#include "engine/system/system.hpp"
#include "engine/system/time_step.hpp"
#include "engine/walls/mesh_builders.hpp"
#include "engine/wear/archard.hpp"

using namespace regocal;

namespace {

MaterialTable sphere_table(double mu_pin) {
  json m = {{"a", {{"density_kg_m3", 2500}, {"youngs_modulus_Pa", 5e7}, {"poisson_ratio", 0.25}}},
            {"ptfe", {{"density_kg_m3", 2100}, {"youngs_modulus_Pa", 1.2e9}, {"poisson_ratio", 0.4}}},
            {"steel", {{"density_kg_m3", 7950}, {"youngs_modulus_Pa", 2e11}, {"poisson_ratio", 0.3}}}};
  json p = {{"a-a", {{"restitution", 0.3}, {"sliding_friction", 0.3}}},
            {"a-ptfe", {{"restitution", 0.3}, {"sliding_friction", mu_pin}}},
            // The disc keeps the sphere in place: static friction 0.9 > mu_pin, and a rolling limit
            // mu_r r F = r F above the torque 2 r mu_pin F of the pin's friction about the disc contact.
            {"a-steel", {{"restitution", 0.3}, {"sliding_friction", 0.9}, {"rolling_friction", 1.0}}}};
  return MaterialTable::from_config(FieldReader(m, "materials", nullptr), FieldReader(p, "pairs", nullptr));
}

}  // namespace

TEST_CASE("one sphere under a load-controlled sliding pin: W = mu F L and V = k W, wear on the track", "[pin_on_disc]") {
  const double r = 5e-4, mu = 0.4, F = 0.5, v = 0.05, k = 1e-11;
  MaterialTable table = sphere_table(mu);
  SystemSettings s;
  s.gravity_m_s2 = {0, 0, 0};
  s.time_step_s = 0.2 * rayleigh_time_step_s(r, 2500, 5e7 / 2.5, 0.25);
  s.threads = 1;
  System sys(table, s);
  const double y0 = 0.0013;  // inside one cell row (cells 0.5 mm): the track is one row of triangles
  sys.particles().add({0.0, y0, r}, r, 0, 2500);
  PlaneWall disc;
  disc.name = "disc";
  disc.material = 2;
  disc.point_m = {0, 0, 0};
  disc.normal = {0, 0, 1};
  sys.add_plane(disc);
  MeshWall pin;
  // 12 x 4 mm plate, 0.5 mm cells, normal -z, bottom just touching the sphere top; centred so the
  // sphere starts 2 mm from its leading end.
  pin.mesh = make_plate({0.004, 0.002, 2 * r}, 0.012, 0.004, 24, 8, false, "pin");
  pin.material = 1;
  pin.one_sided = true;
  pin.load_controlled = true;
  pin.applied_force_z_N = -F;
  pin.dashpot_N_s_m = 20;
  pin.mass_kg = 1e-3;
  const int m = sys.add_mesh(std::move(pin));
  sys.validate_pairs();
  MeshWall& mw = sys.mesh(m);
  // Press until the pin is at rest on the sphere.
  for (int i = 0; i < 40000; ++i) {
    sys.step();
  }
  REQUIRE(mw.contact_force_N.z == Approx(F).epsilon(1e-3));
  // Slide the pin at -v in x (the sphere moves +v relative to it) with wear on.
  mw.wear_model.volume_per_shear_work_m3_J = k;
  mw.wear = WearState(mw.mesh);
  mw.wear_enabled = true;
  mw.mesh.velocity_m_s.x = -v;
  const double t0 = sys.time_s();
  double force_time = 0;
  long steps = 0;
  while (sys.time_s() - t0 < 0.1) {  // 5 mm of sliding
    sys.step();
    force_time += mw.contact_force_N.z * s.time_step_s;
    ++steps;
    if (steps % 500 == 0) apply_wear(mw.mesh, mw.wear, mw.wear_model);
  }
  apply_wear(mw.mesh, mw.wear, mw.wear_model);
  const double L = v * (sys.time_s() - t0);
  const double mean_F = force_time / (sys.time_s() - t0);
  REQUIRE(mean_F == Approx(F).epsilon(0.01));
  double W = 0;
  for (double w : mw.wear.shear_work_J) W += w;
  REQUIRE(W == Approx(mu * F * L).epsilon(0.01));
  const WearSummary summary = summarize_wear(mw.mesh, mw.wear);
  REQUIRE(summary.total_volume_m3 == Approx(k * mu * F * L).epsilon(0.01));
  // The volume sits on the triangles of the track row (|y - y0| within a cell), none elsewhere.
  double on_track = 0;
  for (int t = 0; t < mw.mesh.triangle_count(); ++t) {
    const auto& tri = mw.mesh.triangles[t];
    const double yc = (mw.mesh.vertices[tri[0]].y + mw.mesh.vertices[tri[1]].y + mw.mesh.vertices[tri[2]].y) / 3.0;
    if (std::abs(yc - y0) < 0.25e-3) on_track += mw.wear.wear_volume_m3[t];
  }
  REQUIRE(on_track / summary.total_volume_m3 > 0.99);
  // The pin followed the load only in z: its x velocity is the imposed one.
  REQUIRE(mw.mesh.velocity_m_s.x == -v);
  // The sphere stayed put (it did not roll away with the pin): its shift is the elastic spring travel.
  REQUIRE(std::abs(sys.particles().position_m[0].x) < 0.1 * r);  // elastic tangential + rolling springs only
  for (int t = 0; t < mw.mesh.triangle_count(); ++t) REQUIRE(dot(mw.mesh.normals[t], mw.mesh.reference_normals[t]) > 0.999);
}

TEST_CASE("pin mesh: worn face down, chamfered leading face, consistent orientation", "[pin_on_disc]") {
  const int nx = 8, ny = 2, nz = 3;
  TriangleMesh pin = make_pin_mesh(0.008, 0.002, 0.003, 0.003, 0.001, nx, ny, nz);
  REQUIRE(pin.triangle_count() == 2 * nx * ny + 2 * ny * nz);
  for (int t = 0; t < pin.triangle_count(); ++t) {
    if (is_pin_face_triangle(t, nx, ny)) {
      REQUIRE(pin.normals[t].z == Approx(-1.0));
    } else {  // 45 degree chamfer: normal (-1, 0, -1)/sqrt 2, towards the incoming simulant and the disc
      REQUIRE(pin.normals[t].x == Approx(-std::sqrt(0.5)));
      REQUIRE(pin.normals[t].z == Approx(-std::sqrt(0.5)));
    }
  }
  // Every interior edge is traversed in opposite directions by its two triangles (orientation
  // consistent across the bottom/chamfer edge); an open mesh: boundary edges have one triangle.
  int boundary = 0;
  for (int e = 0; e < pin.edge_count(); ++e) {
    const auto& et = pin.edge_triangles[e];
    if (et[1] < 0) {
      ++boundary;
      continue;
    }
    auto dir = [&](int t) {
      const auto& tri = pin.triangles[t];
      for (int k = 0; k < 3; ++k)
        if (tri[k] == pin.edges[e][0] && tri[(k + 1) % 3] == pin.edges[e][1]) return 1;
      return -1;
    };
    REQUIRE(dir(et[0]) == -dir(et[1]));
  }
  REQUIRE(boundary == 2 * (nx + nz) + 2 * ny);  // the perimeter of the unfolded (nx + nz) x ny strip
  REQUIRE_THROWS_AS(make_pin_mesh(0.008, -1, 0.003, 0, 0, 4, 2, 2), ConfigError);
  // Wear on every face triangle keeps the face non-inverted and recedes it into the pin (+z).
  WearState state(pin);
  WearModel model;
  model.volume_per_shear_work_m3_J = 1e-12;
  for (int t = 0; t < 2 * nx * ny; ++t) state.accumulate(t, 2.0, 1e-3);
  const double z_before = pin.vertices[nx / 2 + (nx + 1)].z;
  apply_wear(pin, state, model);
  REQUIRE(pin.vertices[nx / 2 + (nx + 1)].z > z_before);
  for (int t = 0; t < pin.triangle_count(); ++t) REQUIRE(dot(pin.normals[t], pin.reference_normals[t]) > 0.99);
}
