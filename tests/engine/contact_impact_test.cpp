// Head-on impacts against Hertz theory, restitution, JKR pull-off (tests name the analytic result).
#include <catch2/catch.hpp>
#include <cmath>

#include "tests/engine/test_systems.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {

struct ImpactRecord {
  double peak_force_N = 0, peak_overlap_m = 0, contact_time_s = 0, rebound_speed_m_s = 0;
};

// Two equal spheres (or one sphere and a plane) approaching at relative speed v0.
ImpactRecord impact(bool with_plane, double restitution, double v0, double surface_energy = 0) {
  const double r = 1e-3, E = 1e8, nu = 0.3, rho = 2500;
  PairProps pp;
  pp.restitution = restitution;
  pp.friction = 0.0;
  pp.surface_energy_J_m2 = surface_energy;
  System s(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.002));
  if (with_plane) {
    s.particles().add({0, 0, r + 1e-6}, r, 0, rho);
    s.particles().velocity_m_s[0] = {0, 0, -v0};
    PlaneWall w;
    w.material = 1;
    s.add_plane(w);
  } else {
    s.particles().add({0, 0, 0}, r, 0, rho);
    s.particles().add({0, 0, 2 * r + 1e-6}, r, 0, rho);
    s.particles().velocity_m_s[0] = {0, 0, 0.5 * v0};
    s.particles().velocity_m_s[1] = {0, 0, -0.5 * v0};
  }
  ImpactRecord rec;
  bool started = false, ended = false;
  for (int k = 0; k < 400000 && !ended; ++k) {
    s.step();
    const auto& p = s.particles();
    double overlap, force;
    if (with_plane) {
      overlap = r - p.position_m[0].z;
      force = std::abs(p.force_N[0].z);
    } else {
      overlap = 2 * r - norm(p.position_m[1] - p.position_m[0]);
      force = std::abs(p.force_N[0].z);
    }
    if (overlap > 0) {
      started = true;
      rec.contact_time_s += s.settings().time_step_s;
      rec.peak_overlap_m = std::max(rec.peak_overlap_m, overlap);
      rec.peak_force_N = std::max(rec.peak_force_N, force);
    } else if (started) {
      ended = true;
    }
  }
  const auto& p = s.particles();
  rec.rebound_speed_m_s = with_plane ? p.velocity_m_s[0].z : p.velocity_m_s[1].z - p.velocity_m_s[0].z;
  return rec;
}

// Hertz (1882) elastic impact: delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), t_c = 2.9432 delta_max / v.
struct HertzTheory {
  double overlap, force, duration;
};
HertzTheory hertz_theory(bool with_plane, double v0) {
  const double r = 1e-3, E = 1e8, nu = 0.3, rho = 2500;
  const double m = rho * 4.0 / 3.0 * M_PI * r * r * r;
  const double E_eff = 1.0 / (2 * (1 - nu * nu) / E);
  const double R = with_plane ? r : r / 2, m_eff = with_plane ? m : m / 2;
  const double d = std::pow(15 * m_eff * v0 * v0 / (16 * E_eff * std::sqrt(R)), 0.4);
  return {d, 4.0 / 3.0 * E_eff * std::sqrt(R) * std::pow(d, 1.5), 2.9432 * d / v0};
}

}  // namespace

TEST_CASE("Hertz impact: peak force, peak overlap and contact duration within 2% of theory", "[contact][hertz]") {
  for (bool plane : {false, true}) {
    const double v0 = 0.5;
    ImpactRecord rec = impact(plane, 1.0, v0);
    HertzTheory th = hertz_theory(plane, v0);
    INFO((plane ? "sphere-plane" : "sphere-sphere"));
    CHECK(rec.peak_overlap_m == Approx(th.overlap).epsilon(0.02));
    CHECK(rec.peak_force_N == Approx(th.force).epsilon(0.02));
    CHECK(rec.contact_time_s == Approx(th.duration).epsilon(0.02));
    // e = 1: elastic, rebound at the impact speed
    CHECK(rec.rebound_speed_m_s == Approx(v0).epsilon(0.005));
  }
}

TEST_CASE("restitution coefficient reproduced within 2% for e in {0.3, 0.5, 0.9}", "[contact][damping]") {
  for (double e : {0.3, 0.5, 0.9}) {
    for (bool plane : {false, true}) {
      for (double v0 : {0.1, 1.0}) {
        ImpactRecord rec = impact(plane, e, v0);
        INFO("e = " << e << (plane ? " plane" : " sphere") << " v0 = " << v0);
        CHECK(rec.rebound_speed_m_s / v0 == Approx(e).epsilon(0.02));
      }
    }
  }
}

TEST_CASE("JKR contact radius solves the JKR overlap relation and reduces to Hertz", "[contact][jkr]") {
  const double R = 5e-4, E = 1e7, gamma = 0.05;
  for (double d : {-1e-7, 0.0, 1e-7, 1e-6, 1e-5}) {
    const double a = jkr_contact_radius_m(d, R, E, gamma);
    const double d_back = a * a / R - 2.0 * std::sqrt(M_PI * gamma * a / E);
    CHECK(d_back == Approx(d).margin(1e-15 + 1e-9 * std::abs(d)));
  }
  // Vanishing surface energy: the JKR force tends to Hertz.
  const double d = 1e-5;
  const double a = jkr_contact_radius_m(d, R, E, 1e-14);
  CHECK(jkr_normal_force_N(a, R, E, 1e-14) == Approx(hertz_elastic_force_N(E, R, d)).epsilon(1e-4));
}

TEST_CASE("JKR warm-started solve (Halley) lands on the cold solve's root, and the loop's force form equals eq 2.44",
          "[contact][jkr]") {
  const double R = 4e-4, E = 1.07e6;
  for (double gamma : {1e-7, 0.005, 0.05}) {
    const double c = jkr_radius_coefficient_sqrt_m(E, gamma), k = jkr_adhesion_coefficient_N_m1_5(E, gamma);
    const double d_sep = jkr_separation_distance_m(R, E, gamma);
    // Overlaps from near the separation point to 5 % of R, each solved from a warm start 30 % away
    // (far more than a time step moves it) and cold: the same root to 1e-14, and the relation holds.
    for (double d : {-0.99 * d_sep, -0.5 * d_sep, 0.0, 1e-7, 1e-6, 2e-5}) {
      const double cold = jkr_contact_radius_m(d, R, E, gamma);
      for (double start : {0.7, 1.3}) {
        const double warm = jkr_contact_radius_m(d, R, E, gamma, start * cold);
        CHECK(warm == Approx(cold).epsilon(1e-14));
      }
      const double d_back = cold * cold / R - c * std::sqrt(cold);
      CHECK(d_back == Approx(d).margin(1e-15 + 1e-12 * std::abs(d)));
      const double x = jkr_sqrt_contact_radius_from_coefficient_m05(d, R, c, 0.0);
      CHECK(x * x == Approx(cold).epsilon(1e-15));
      const double f_244 = jkr_normal_force_N(cold, R, E, gamma);
      CHECK(jkr_normal_force_at_root_N(x, d, c, E, k) == Approx(f_244).epsilon(1e-12).margin(1e-12 * 3 * M_PI * gamma * R));
    }
  }
}

TEST_CASE("JKR pull-off force within 3% of 3 pi gamma R* (gamma = surface energy, w = 2 gamma)", "[contact][jkr]") {
  const double r = 5e-4, E = 1e7, nu = 0.3, rho = 2500, gamma = 0.05;
  PairProps pp;
  pp.restitution = 1.0;  // no damping: the quasi-static JKR curve
  pp.friction = 0.0;
  pp.surface_energy_J_m2 = gamma;
  System s(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.05));
  s.particles().add({0, 0, 0}, r, 0, rho);
  s.particles().add({0, 0, 2 * r - 1e-6}, r, 0, rho);
  // Driven kinematically (a huge mass the contact cannot accelerate): the spheres move apart at a
  // prescribed slow speed.
  for (int i = 0; i < 2; ++i) s.particles().inv_mass_1_kg[i] = s.particles().inv_inertia_1_kg_m2[i] = 1e-12;
  const double u = 1e-4;
  double min_force = 0;
  bool separated = false;
  for (int k = 0; k < 2000000 && !separated; ++k) {
    s.particles().velocity_m_s[0] = {0, 0, -0.5 * u};
    s.particles().velocity_m_s[1] = {0, 0, 0.5 * u};
    s.step();
    const double fz = s.particles().force_N[1].z;  // on the upper sphere: negative = pulled down (tension)
    min_force = std::min(min_force, fz);
    if (s.stats().contacts == 0 && norm(s.particles().position_m[1] - s.particles().position_m[0]) > 2 * r) separated = true;
  }
  REQUIRE(separated);
  const double R_eff = r / 2, E_eff = E / (2 * (1 - nu * nu));
  CHECK(-min_force == Approx(jkr_pull_off_force_N(R_eff, gamma)).epsilon(0.03));
  // The contact broke near the JKR separation distance, not at zero overlap.
  const double gap = norm(s.particles().position_m[1] - s.particles().position_m[0]) - 2 * r;
  CHECK(gap == Approx(jkr_separation_distance_m(R_eff, E_eff, gamma)).epsilon(0.05));
}

TEST_CASE("surface energy 0 gives exactly the Hertz-Mindlin run", "[contact][jkr]") {
  ImpactRecord a = impact(false, 0.5, 0.3, 0.0);
  ImpactRecord b = impact(false, 0.5, 0.3);
  CHECK(a.peak_force_N == b.peak_force_N);
  CHECK(a.rebound_speed_m_s == b.rebound_speed_m_s);
  // while a positive surface energy changes the rebound (adhesion absorbs energy)
  ImpactRecord c = impact(false, 0.5, 0.3, 0.05);
  CHECK(c.rebound_speed_m_s < 0.99 * b.rebound_speed_m_s);
}
