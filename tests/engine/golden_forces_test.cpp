// Golden forces (in the spirit of LAMMPS unittest/force-styles/tests/*.yaml): forces and torques of
// every pair law and every wall kind at fixed inputs, over a few steps so that contact histories
// (Mindlin spring, stick/slip, EPSD rolling spring, JKR warm start, mesh feature slots, wear) are
// part of what is pinned. The table was generated from the engine at commit 82b0798, before the
// force loop was split into named steps (issue #17), and is kept to 1e-12 relative: an unintended
// change of any force law, its operation order included, fails here with the name of the number.
//
// Regenerate (only when a law changes on purpose, with the engine version bumped):
//   REGOCAL_GOLDEN_PRINT=/tmp/golden.inc build/tests/test_engine "golden*"
// and copy the file over tests/engine/golden_forces_table.inc.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "engine/contact/contact_force.hpp"
#include "engine/materials/material_table.hpp"
#include "engine/walls/mesh_builders.hpp"
#include "tests/engine/test_systems.hpp"

using namespace regocal;

namespace {

using Observations = std::vector<std::pair<std::string, std::vector<double>>>;

void record(Observations& obs, const std::string& name, const Vec3& v) { obs.push_back({name, {v.x, v.y, v.z}}); }
void record(Observations& obs, const std::string& name, double v) { obs.push_back({name, {v}}); }

// Regolith-like grain (1 mm radius, E = 10 MPa) on itself and on steel.
Material grain() { return {"grain", 2500, 1e7, 0.25}; }
Material steel() { return {"steel", 7950, 2e11, 0.3}; }

struct LawCase {
  const char* name;
  PairLaw law;
  // Geometry at step k: overlap d0 + k dd, the normal tilting about y by k dphi (turns the history).
  double overlap0_m, overlap_step_m;
  Vec3 velocity_m_s, spin_rad_s;
};

std::vector<LawCase> law_cases() {
  const Material g = grain();
  // make_pair_law(a, b, e, mu_s, mu_d, mu_r, rolling damping, gamma, rolling model)
  return {
      {"hertz", make_pair_law(g, g, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0), 2e-6, 1e-6, {0, 0, -0.02}, {}},
      {"hertz_damping", make_pair_law(g, g, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0), 2e-6, 1e-6, {0, 0, -0.02}, {}},
      // Sticks for the first steps, then slides at mu_d (the spring grows by v_t dt per step; no
      // damping, which at this speed would exceed the Coulomb limit at once).
      {"mindlin", make_pair_law(g, g, 1.0, 0.2, 0.15, 0.0, 0.0, 0.0), 5e-6, 2e-7, {0.1, 0.03, -0.01}, {}},
      // Approaches, then pulls apart into tension (negative overlap, the contact persists).
      {"jkr", make_pair_law(g, g, 0.5, 0.5, 0.5, 0.0, 0.0, 0.05), 1e-6, -3e-7, {0.05, 0, 0.01}, {}},
      {"epsd", make_pair_law(g, g, 0.5, 0.5, 0.5, 0.1, 0.0, 0.0), 5e-6, 1e-7, {0.01, 0, 0}, {0, 100, 5}},
      {"epsd_damped", make_pair_law(g, g, 0.5, 0.5, 0.5, 0.1, 0.3, 0.0), 5e-6, 1e-7, {0.01, 0, 0}, {0, 100, 5}},
      {"epsd2", make_pair_law(g, g, 0.5, 0.5, 0.5, 0.1, 0.0, 0.0, RollingModel::Epsd2), 5e-6, 1e-7, {0.01, 0, 0},
       {0, 100, 5}},
      {"jkr_epsd_steel", make_pair_law(g, steel(), 0.3, 0.5, 0.45, 0.1, 0.2, 0.02), 3e-6, 5e-7, {0.05, -0.02, -0.01},
       {3, 20, 0}},
  };
}

// The composer alone, 6 steps per law with the same history.
Observations composer_observations() {
  Observations obs;
  const double r = 1e-3, m = 2500 * 4.0 / 3.0 * M_PI * r * r * r, dt = 2e-6, dphi = 0.02;
  for (const LawCase& c : law_cases()) {
    ContactHistory h;
    for (int k = 0; k < 6; ++k) {
      ContactGeometry g;
      g.normal = {std::sin(k * dphi), 0, std::cos(k * dphi)};
      g.overlap_m = c.overlap0_m + k * c.overlap_step_m;
      g.relative_velocity_m_s = c.velocity_m_s;
      g.relative_spin_rad_s = c.spin_rad_s;
      g.radius_eff_m = 0.5 * r;
      g.mass_eff_kg = 0.5 * m;
      g.rolling_inertia_kg_m2 = 0.5 * 1.4 * m * r * r;
      ContactForce f;
      const bool touching = contact_force(c.law, g, h, dt, f);
      const std::string at = std::string(c.name) + "/step" + std::to_string(k) + "/";
      record(obs, at + "touching", touching ? 1.0 : 0.0);
      record(obs, at + "force_N", f.force_N);
      record(obs, at + "tangential_force_N", f.tangential_force_N);
      record(obs, at + "rolling_torque_Nm", f.rolling_torque_Nm);
      record(obs, at + "normal_force_N", f.normal_force_N);
      record(obs, at + "history_spring_m", h.tangential_spring_m);
      record(obs, at + "history_sliding", h.sliding);
      record(obs, at + "history_jkr_radius_m", h.jkr_contact_radius_m);
    }
  }
  return obs;
}

// A System with particles of material 0 ("a") and walls of material 1 ("wall"), gravity on.
System make_system(const test::PairProps& pp) {
  const double r = 1e-3, E = 1e7, nu = 0.25, rho = 2500;
  return System(test::one_material_table(E, nu, rho, pp, 2e11), test::settings_for(r, E, nu, rho, 0.2, {0, 0, -9.81}));
}

void add_particle(System& s, const Vec3& x, const Vec3& v, const Vec3& w) {
  s.particles().add(x, 1e-3, 0, 2500);
  s.particles().velocity_m_s.back() = v;
  s.particles().angular_velocity_rad_s.back() = w;
}

// Force and torque of every particle (found by id: the neighbour list re-orders them) per step.
void record_particles(Observations& obs, const std::string& at, const System& s) {
  const Particles& p = s.particles();
  for (std::uint32_t id = 0; id < p.size(); ++id)
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.id[i] != id) continue;
      record(obs, at + "p" + std::to_string(id) + "/force_N", p.force_N[i]);
      record(obs, at + "p" + std::to_string(id) + "/torque_N_m", p.torque_N_m[i]);
    }
}

// Steps the system 8 times, recording after each step every particle's force and torque under
// "<name>/step<k>/", and what `extra(at)` records there.
template <class Extra>
void step_and_record(System& s, Observations& obs, const std::string& name, Extra extra) {
  for (int k = 0; k < 8; ++k) {
    s.step();
    const std::string at = name + "/step" + std::to_string(k) + "/";
    record_particles(obs, at, s);
    extra(at);
  }
}

test::PairProps rough_rolling() {
  test::PairProps pp;
  pp.restitution = 0.5;
  pp.friction = 0.5;
  pp.dynamic_friction = 0.4;
  pp.rolling = 0.1;
  return pp;
}

Observations pair_pass_observations() {
  Observations obs;
  test::PairProps pp = rough_rolling();
  pp.surface_energy_J_m2 = 0.02;
  System s = make_system(pp);
  add_particle(s, {0, 0, 5e-3}, {0.02, 0, -0.01}, {0, 30, 0});
  add_particle(s, {0.3e-3, 0.1e-3, 5e-3 + 1.95e-3}, {-0.01, 0.01, -0.03}, {5, -20, 2});
  add_particle(s, {1.995e-3, 0, 5e-3}, {-0.05, 0, 0}, {0, 0, 10});
  step_and_record(s, obs, "pairs", [](const std::string&) {});
  return obs;
}

Observations plane_observations() {
  Observations obs;
  System s = make_system(rough_rolling());
  PlaneWall floor;
  floor.material = 1;
  floor.surface_velocity_m_s = {0.01, 0, 0};
  floor.measure_force = true;
  s.add_plane(floor);
  PlaneWall tilted;
  tilted.material = 1;
  tilted.point_m = {0.01, 0, 0.005};
  tilted.normal = Vec3{-1, 0, 1} / std::sqrt(2.0);
  tilted.velocity_m_s = {0, 0, 0.002};
  s.add_plane(tilted);
  add_particle(s, {0, 0, 0.99e-3}, {0.05, 0, -0.02}, {0, 10, 0});
  add_particle(s, {0.01 - 0.70e-3, 0.004, 0.005 + 0.70e-3}, {0.01, 0.02, -0.01}, {1, 0, -3});
  step_and_record(s, obs, "plane", [&](const std::string& at) { record(obs, at + "floor_force_N", s.plane_force_N(0)); });
  return obs;
}

Observations cylinder_observations() {
  Observations obs;
  System s = make_system(rough_rolling());
  CylinderWall tube;
  tube.material = 1;
  tube.radius_m = 5e-3;
  tube.height_m = 0.01;
  tube.velocity_m_s = {0, 0, 0.01};
  s.add_cylinder(tube);
  add_particle(s, {4.01e-3, 0, 4e-3}, {0.01, 0.03, -0.01}, {0, 0, 20});  // inner face
  add_particle(s, {-4.4e-3, 0, -0.7e-3}, {0, 0.01, 0.02}, {0, 5, 0});    // under the bottom rim
  step_and_record(s, obs, "cylinder", [](const std::string&) {});
  return obs;
}

// A moving plate mesh of 2 x 2 cells with wear on: one grain on a face, one crossing a cell's
// diagonal edge from one face to the next, one leaving the interior vertex, one over the boundary
// edge (features change between steps, so the slot matching is exercised).
Observations mesh_observations() {
  Observations obs;
  System s = make_system(rough_rolling());
  MeshWall w;
  w.mesh = make_plate({0, 0, 0}, 8e-3, 8e-3, 2, 2);
  w.mesh.velocity_m_s = {0.02, 0, 0};
  w.material = 1;
  w.wear_enabled = true;
  w.wear_model.volume_per_shear_work_m3_J = 1e-12;
  s.add_mesh(std::move(w));
  add_particle(s, {-2.5e-3, -1.0e-3, 0.99e-3}, {0.01, 0, -0.01}, {0, 5, 0});
  add_particle(s, {1.5e-3, 1.5e-3 - 20e-6, 0.995e-3}, {0, 0.4, 0}, {0, 0, 0});
  add_particle(s, {1e-6, -1e-6, 0.98e-3}, {0.3, -0.3, 0}, {2, 2, 0});
  add_particle(s, {4.0e-3 + 0.2e-3, -2.5e-3, 0.9e-3}, {-0.02, 0, 0}, {0, 0, 0});
  step_and_record(s, obs, "mesh", [&](const std::string& at) {
    record(obs, at + "mesh_force_N", s.mesh(0).contact_force_N);
    record(obs, at + "mesh_contacts", s.mesh(0).contact_count);
  });
  const WearState& wear = s.mesh(0).wear;
  obs.push_back({"mesh/shear_work_J", wear.shear_work_J});
  obs.push_back({"mesh/normal_impulse_N_s", wear.normal_impulse_N_s});
  obs.push_back({"mesh/force_sliding_J", wear.force_sliding_J});
  return obs;
}

Observations all_observations() {
  Observations all;
  for (auto part : {composer_observations, pair_pass_observations, plane_observations, cylinder_observations,
                    mesh_observations}) {
    Observations o = part();
    all.insert(all.end(), o.begin(), o.end());
  }
  return all;
}

// Generated at 82b0798 (see the header): name -> values.
const std::map<std::string, std::vector<double>> kGolden = {
#include "tests/engine/golden_forces_table.inc"
};

// |a - b| <= 1e-12 |b|, with the scale of a vector its norm (a component that is zero in the table
// must then be zero to that scale too, not exactly).
bool close(const std::vector<double>& got, const std::vector<double>& want) {
  if (got.size() != want.size()) return false;
  double scale2 = 0;
  for (double w : want) scale2 += w * w;
  const double tol = 1e-12 * std::sqrt(scale2);
  for (std::size_t k = 0; k < got.size(); ++k)
    if (!(std::abs(got[k] - want[k]) <= tol)) return false;
  return true;
}

std::string show(const std::vector<double>& v) {
  std::string s;
  char buf[40];
  for (double x : v) {
    std::snprintf(buf, sizeof buf, "%s%.17g", s.empty() ? "" : ", ", x);
    s += buf;
  }
  return "{" + s + "}";
}

}  // namespace

TEST_CASE("golden forces: every pair law and wall kind reproduces its table to 1e-12", "[golden]") {
  const Observations obs = all_observations();
  if (const char* path = std::getenv("REGOCAL_GOLDEN_PRINT")) {
    std::FILE* f = std::fopen(path, "w");
    REQUIRE(f);
    for (const auto& [name, values] : obs) std::fprintf(f, "    {\"%s\", %s},\n", name.c_str(), show(values).c_str());
    std::fclose(f);
  }
  REQUIRE(obs.size() == kGolden.size());
  std::size_t failures = 0;
  for (const auto& [name, values] : obs) {
    auto it = kGolden.find(name);
    if (it == kGolden.end()) {
      FAIL_CHECK(name << " is not in the table");
      ++failures;
      continue;
    }
    if (!close(values, it->second)) {
      FAIL_CHECK(name << ": got " << show(values) << ", table " << show(it->second));
      ++failures;
    }
  }
  CHECK(failures == 0);
}

TEST_CASE("golden forces: the table exercises what it claims to", "[golden]") {
  // Guards against a table that pins nothing: the cases must actually stick and slide, pull in
  // tension, mobilise rolling and touch every wall.
  std::map<std::string, std::vector<double>> t(kGolden.begin(), kGolden.end());
  CHECK(t.at("mindlin/step0/history_sliding")[0] == 0.0);
  CHECK(t.at("mindlin/step5/history_sliding")[0] == 1.0);
  CHECK(t.at("jkr/step5/touching")[0] == 1.0);
  CHECK(t.at("jkr/step5/normal_force_N")[0] < 0.0);  // adhesive contact in tension
  CHECK(t.at("epsd/step3/rolling_torque_Nm")[1] != 0.0);
  CHECK(t.at("epsd2/step3/rolling_torque_Nm")[1] != t.at("epsd/step3/rolling_torque_Nm")[1]);
  CHECK(t.at("hertz_damping/step2/normal_force_N")[0] != t.at("hertz/step2/normal_force_N")[0]);
  CHECK(t.at("plane/step3/floor_force_N")[2] < 0.0);  // pushed down (by step 7 the grain rebounds)
  CHECK(t.at("cylinder/step0/p0/force_N")[0] < 0.0);  // pushed inwards by the face
  CHECK(t.at("cylinder/step0/p1/force_N")[0] > 0.0);  // pushed inwards and down by the bottom rim
  CHECK(t.at("cylinder/step0/p1/force_N")[2] < 0.0);
  CHECK(t.at("mesh/step7/mesh_contacts")[0] >= 3.0);
  double work = 0;
  for (double w : t.at("mesh/shear_work_J")) work += w;
  CHECK(work > 0.0);
}
