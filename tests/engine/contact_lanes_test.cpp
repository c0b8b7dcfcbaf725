// The four-lane contact kernel (engine/contact/contact_lanes.hpp) against the scalar law, bit for
// bit: on random contacts of every law variant the engine ships (Hertz and JKR, EPSD and EPSD2
// rolling, sticking and sliding), and over whole runs of a cohesive, rolling, polydisperse packing
// with the kernel on and off, at 1 and 2 threads.
#include <catch2/catch.hpp>
#include <cstring>
#include <memory>
#include <random>
#include <vector>

#include "engine/contact/contact_lanes.hpp"
#include "engine/particles/insertion.hpp"
#include "engine/system/pair_contact.hpp"
#include "tests/engine/test_systems.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {
const double E = 1e7, nu = 0.3, rho = 2500;

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same_bits(const Vec3& a, const Vec3& b) { return same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z); }

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  const Vec3 v{n(rng), n(rng), n(rng)};
  return v * (1.0 / norm(v));
}

// One random pair (particles 2c, 2c+1 of `p`) and the history it brings from the last step.
struct Case {
  ContactHistory history;
  bool has_history = false;
};

Case random_pair(std::mt19937_64& rng, const PairLaw& law, Particles& p) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double r_i = 3e-4 + 7e-4 * u(rng), r_j = 3e-4 + 7e-4 * u(rng);
  const double R = r_i * r_j / (r_i + r_j);
  // Mostly compressed (0 to 2 % of R*), some in JKR tension or just apart.
  const double d_sep = uses_jkr(law) ? jkr_separation_distance_m(R, law.effective_youngs_Pa, law.surface_energy_J_m2) : 1e-7;
  const double overlap = u(rng) < 0.85 ? 0.02 * R * u(rng) * u(rng) : -1.2 * d_sep * u(rng);
  const Vec3 n = random_unit(rng);
  const Vec3 x_j{u(rng), u(rng), u(rng)};
  p.add(x_j + (r_i + r_j - overlap) * n, r_i, 0, rho);
  p.add(x_j, r_j, 0, rho);
  const std::size_t i = p.size() - 2, j = p.size() - 1;
  p.velocity_m_s[i] = 0.05 * u(rng) * random_unit(rng);
  p.velocity_m_s[j] = 0.05 * u(rng) * random_unit(rng);
  p.angular_velocity_rad_s[i] = 200.0 * u(rng) * random_unit(rng);
  p.angular_velocity_rad_s[j] = 200.0 * u(rng) * random_unit(rng);
  Case c;
  c.has_history = u(rng) < 0.9;
  if (!c.has_history) return c;
  // A history of about the size the law would leave: springs up to twice the Coulomb and rolling
  // limits (so some contacts stick and some slide), a JKR radius solved at a nearby overlap (the
  // warm start), the spring a little out of the tangent plane (the rotation into it).
  const double a = uses_jkr(law) ? jkr_contact_radius_m(std::max(overlap, 0.0) * (0.95 + 0.1 * u(rng)) + 1e-12, R,
                                                        law.effective_youngs_Pa, law.surface_energy_J_m2)
                                 : hertz_contact_radius_m(R, std::max(overlap, 1e-12));
  const double load_N = hertz_elastic_force_N(law.effective_youngs_Pa, R, std::max(overlap, 1e-12)) + 1e-9;
  const double k_t = mindlin_tangential_stiffness_N_m(law.effective_shear_Pa, a);
  c.history.tangential_spring_m = (2.0 * law.static_friction * load_N / k_t * u(rng)) * random_unit(rng);
  c.history.rolling_torque_Nm = (2.0 * law.rolling_friction * R * load_N * u(rng)) * random_unit(rng);
  c.history.jkr_contact_radius_m = uses_jkr(law) ? a : 0.0;
  c.history.touching = 1;
  c.history.sliding = u(rng) < 0.3 ? 1 : 0;
  return c;
}

// Stages pair (i, j) with history h at entry e, as the pair pass does (pair_forces.cpp).
void stage(ContactLanes& c, std::size_t e, const Particles& p, std::size_t i, std::size_t j, const Case& k) {
  const Vec3 d = p.position_m[i] - p.position_m[j];
  c.dx[e] = d.x, c.dy[e] = d.y, c.dz[e] = d.z, c.dist2[e] = norm2(d);
  c.r_i[e] = p.radius_m[i], c.r_j[e] = p.radius_m[j], c.inv_m_i[e] = p.inv_mass_1_kg[i], c.inv_m_j[e] = p.inv_mass_1_kg[j];
  const Vec3 vi = p.velocity_m_s[i], vj = p.velocity_m_s[j], wi = p.angular_velocity_rad_s[i], wj = p.angular_velocity_rad_s[j];
  c.vix[e] = vi.x, c.viy[e] = vi.y, c.viz[e] = vi.z, c.vjx[e] = vj.x, c.vjy[e] = vj.y, c.vjz[e] = vj.z;
  c.wix[e] = wi.x, c.wiy[e] = wi.y, c.wiz[e] = wi.z, c.wjx[e] = wj.x, c.wjy[e] = wj.y, c.wjz[e] = wj.z;
  c.stage_history(e, k.history, k.has_history);
}

struct Tally {
  int compressed_with_history = 0, regular = 0, regular_outside = 0, mismatches = 0, slid = 0, capped = 0;
};

// n random contacts of `law` through both; every regular lane must match the scalar law bit for bit.
Tally compare_on_random_contacts(const PairLaw& law, unsigned seed, int n) {
  std::mt19937_64 rng(seed);
  Particles p;
  std::vector<Case> cases;
  for (int c = 0; c < n; ++c) cases.push_back(random_pair(rng, law, p));
  // In blocks of the lanes' capacity, as the pair pass computes them.
  const auto block = std::make_unique<ContactLanes>();
  ContactLanes& lanes = *block;
  const int capacity = static_cast<int>(ContactLanes::kCapacity);
  const double dt = 2e-6;
  Tally t;
  for (int c = 0; c < n; ++c) {
    if (c % capacity == 0) {
      lanes.count = std::min(capacity, n - c);
      for (int e = 0; e < static_cast<int>(lanes.count); ++e) stage(lanes, e, p, 2 * (c + e), 2 * (c + e) + 1, cases[c + e]);
      if (lanes.count % 4 != 0) lanes.pad();
      contact_force_lanes(law, dt, lanes);
    }
    const std::size_t i = 2 * c, j = i + 1;
    const ContactGeometry g = pair_contact_geometry(p, i, j, false);
    const bool expected_regular_possible = cases[c].has_history && g.overlap_m > 0;
    t.compressed_with_history += expected_regular_possible;
    const std::size_t e = c % capacity;
    if (!lanes.regular[e]) continue;
    ++t.regular;
    if (!expected_regular_possible) {
      ++t.regular_outside;
      continue;
    }
    ContactHistory h = cases[c].history;
    ContactForce cf;
    REQUIRE(contact_force(law, g, h, dt, cf));
    const double a_i = p.radius_m[i] - 0.5 * g.overlap_m, a_j = p.radius_m[j] - 0.5 * g.overlap_m;
    const Vec3 n_x_ft = cross(g.normal, cf.tangential_force_N);
    const bool same = same_bits(cf.force_N, {lanes.fx[e], lanes.fy[e], lanes.fz[e]}) &&
                      same_bits(cf.rolling_torque_Nm - a_i * n_x_ft, {lanes.tix[e], lanes.tiy[e], lanes.tiz[e]}) &&
                      same_bits(-cf.rolling_torque_Nm - a_j * n_x_ft, {lanes.tjx[e], lanes.tjy[e], lanes.tjz[e]}) &&
                      same_bits(h.tangential_spring_m, {lanes.sx[e], lanes.sy[e], lanes.sz[e]}) &&
                      same_bits(h.rolling_torque_Nm, {lanes.mx[e], lanes.my[e], lanes.mz[e]}) &&
                      same_bits(h.jkr_contact_radius_m, lanes.jkr_a[e]) && (h.sliding ? 1.0 : 0.0) == lanes.sliding[e] &&
                      same_bits(g.overlap_m / std::min(p.radius_m[i], p.radius_m[j]), lanes.overlap_ratio[e]);
    t.mismatches += !same;
    t.slid += h.sliding;
    // The rolling cap: a capped torque has the limit's magnitude mu_r R* |F_n| (Hertz: F_n is the
    // normal force; JKR adds the pull-off, not checked here).
    const double cap = law.rolling_friction * g.radius_eff_m * std::abs(cf.normal_force_N);
    t.capped += !uses_jkr(law) && law.rolling_friction > 0 && std::abs(norm(h.rolling_torque_Nm) - cap) <= 1e-12 * cap;
  }
  return t;
}

PairLaw law_of(const PairProps& pp) { return one_material_table(E, nu, rho, pp).pair(0, 0); }
}  // namespace

TEST_CASE("the four-lane contact kernel gives the scalar law's bits on random contacts of every shipped law", "[contact][lanes]") {
  struct Variant {
    const char* name;
    double gamma, rolling;
    const char* model;
  };
  const Variant variants[] = {{"Hertz, no rolling", 0, 0, "epsd"},        {"Hertz, EPSD2", 0, 0.3, "epsd2"},
                              {"Hertz, EPSD", 0, 0.1, "epsd"},            {"JKR 1e-7 J/m^2, EPSD2", 1e-7, 0.3, "epsd2"},
                              {"JKR 0.02 J/m^2, EPSD2", 0.02, 0.3, "epsd2"}, {"JKR 0.05 J/m^2, EPSD", 0.05, 0.1, "epsd"}};
  unsigned seed = 1;
  for (const Variant& v : variants) {
    SECTION(v.name) {
      PairProps pp;
      pp.friction = 0.5;
      pp.dynamic_friction = 0.4;
      pp.surface_energy_J_m2 = v.gamma;
      pp.rolling = v.rolling;
      pp.rolling_model = v.model;
      const PairLaw law = law_of(pp);
      REQUIRE(lanes_support(law));
      const Tally t = compare_on_random_contacts(law, seed, 4000);
      CHECK(t.mismatches == 0);
      CHECK(t.regular_outside == 0);  // never a lane the kernel does not take (no history, not compressed)
      // It takes almost every compressed contact with a history (the warm JKR solve converges).
      CHECK(t.regular >= 0.98 * t.compressed_with_history);
      CHECK(t.slid > 100);  // both Coulomb branches were exercised
      if (v.rolling > 0 && v.gamma == 0) CHECK(t.capped > 100);  // and the rolling cap
    }
    ++seed;
  }
}

TEST_CASE("the laws the kernel leaves to the scalar law: the viscous part of EPSD rolling", "[contact][lanes]") {
  PairProps pp;
  pp.rolling = 0.1;
  pp.rolling_damping = 0.3;
  CHECK_FALSE(lanes_support(law_of(pp)));
  pp.rolling_damping = 0;
  CHECK(lanes_support(law_of(pp)));
}

namespace {
// An empty system of cohesive, rolling grains (material 0) and walls (material 1), the kernel on
// or off, at `threads` threads.
System cohesive_system(bool four_lanes, int threads) {
  PairProps pp;
  pp.restitution = 0.4;
  pp.friction = 0.5;
  pp.dynamic_friction = 0.45;
  pp.rolling = 0.2;
  pp.rolling_model = "epsd2";
  pp.surface_energy_J_m2 = 0.02;
  SystemSettings st = settings_for(3e-4, E, nu, rho, 0.2, {0, 0, -9.81});
  st.threads = threads;
  st.four_lane_contacts = four_lanes;
  return System(one_material_table(E, nu, rho, pp), st);
}

// The floor (measuring its force) and, with `sides`, the four side planes of a box of base L.
void add_floor(System& s, const Vec3& L, bool sides) {
  const Vec3 normals[5] = {{0, 0, 1}, {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}};
  const Vec3 points[5] = {{0, 0, 0}, {0, 0, 0}, {L.x, 0, 0}, {0, 0, 0}, {0, L.y, 0}};
  for (int k = 0; k < (sides ? 5 : 1); ++k) {
    PlaneWall w;
    w.material = 1;
    w.point_m = points[k];
    w.normal = normals[k];
    w.measure_force = k == 0;
    s.add_plane(w);
  }
}

// The same particles in the same order with the same positions, velocities and spins, bit for bit.
bool same_state(const System& x, const System& y) {
  const Particles &a = x.particles(), &b = y.particles();
  bool same = a.size() == b.size();
  for (std::size_t i = 0; same && i < a.size(); ++i)
    same = a.id[i] == b.id[i] && same_bits(a.position_m[i], b.position_m[i]) && same_bits(a.velocity_m_s[i], b.velocity_m_s[i]) &&
           same_bits(a.angular_velocity_rad_s[i], b.angular_velocity_rad_s[i]);
  return same;
}

// 300 polydisperse cohesive grains with rolling resistance settling for 0.12 s in a box of five
// planes, or in a tube (a cylinder on a floor plane) that lifts at 5 cm/s after 0.06 s.
System cohesive_packing(bool four_lanes, int threads, bool tube) {
  System s = cohesive_system(four_lanes, threads);
  const double dt = s.settings().time_step_s;
  const Vec3 L{0.006, 0.006, 0.02};
  json sd = {{"kind", "uniform"}, {"min_radius_m", 3e-4}, {"max_radius_m", 6e-4}};
  const InsertionRegion region = tube ? InsertionRegion::cylinder(0, 0, 0.0033, 0, 0.02) : InsertionRegion::box({0, 0, 0}, L);
  insert_particles(s.particles(), region, 300, SizeDistribution::from_config(FieldReader(sd, "size_distribution", nullptr)), 0,
                   rho, 3, "n");
  add_floor(s, L, !tube);
  if (tube) {
    CylinderWall c;
    c.material = 1;
    c.radius_m = 0.004;
    c.height_m = 0.025;
    s.add_cylinder(c);
  }
  s.run(static_cast<long>(0.06 / dt));
  if (tube) s.cylinder(0).velocity_m_s = {0, 0, 0.05};
  s.run(static_cast<long>(0.06 / dt));
  return s;
}
}  // namespace

TEST_CASE("a cohesive rolling packing in a box and in a lifting tube gives the same bits with the four-lane kernel on and off, at 1 and 2 threads",
          "[contact][lanes][determinism]") {
  for (bool tube : {false, true}) {
    const System scalar = cohesive_packing(false, 1, tube);
    REQUIRE(scalar.stats().contacts > scalar.particles().size());  // a packing, in contact
    for (int threads : {1, 2}) {
      const System lanes = cohesive_packing(true, threads, tube);
      CHECK(same_state(lanes, scalar));
      CHECK(same_bits(lanes.plane_force_N(0), scalar.plane_force_N(0)));  // the floor's measured force
      CHECK(scalar.plane_force_N(0).z < 0);  // the grains press on it
    }
  }
}

namespace {
// A grain of 4 mm radius on the floor of a box, buried by 700 grains of 0.3-0.4 mm: its row of the
// half list holds more pairs than a block of lanes (ContactLanes::kCapacity), so the pair pass
// computes it through the scalar law (pair_row_scalar) while the other rows go four at a time.
System big_grain_packing(bool four_lanes, int threads) {
  System s = cohesive_system(four_lanes, threads);
  const Vec3 L{0.012, 0.012, 0.016};
  s.particles().add({0.006, 0.006, 0.004}, 0.004, 0, rho);
  json sd = {{"kind", "uniform"}, {"min_radius_m", 3e-4}, {"max_radius_m", 4e-4}};
  insert_particles(s.particles(), InsertionRegion::box({0, 0, 0}, L), 700,
                   SizeDistribution::from_config(FieldReader(sd, "size_distribution", nullptr)), 0, rho, 5, "n");
  add_floor(s, L, true);
  s.run(static_cast<long>(0.08 / s.settings().time_step_s));
  return s;
}
}  // namespace

TEST_CASE("a pair row longer than a block of lanes goes through the scalar law: the same bits with the kernel on and off",
          "[contact][lanes][determinism]") {
  const System scalar = big_grain_packing(false, 1);
  REQUIRE(scalar.longest_pair_row() > ContactLanes::kCapacity);
  REQUIRE(scalar.stats().contacts > scalar.particles().size());
  for (int threads : {1, 2}) {
    const System lanes = big_grain_packing(true, threads);
    REQUIRE(lanes.longest_pair_row() == scalar.longest_pair_row());
    CHECK(same_state(lanes, scalar));
  }
}
