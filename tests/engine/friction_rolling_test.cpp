// Coulomb friction on an incline and EPSD rolling resistance against rigid-body mechanics.
#include <catch2/catch.hpp>
#include <cmath>

#include "tests/engine/test_systems.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {
const double r = 1e-3, E = 1e7, nu = 0.3, rho = 2500, g = 9.81;

// A non-rotating sphere (a "block": rotation locked) resting on a plane tilted by theta; gravity
// along -z, plane normal tilted about y. Returns the down-slope displacement after `time_s`.
double incline_displacement(double theta, double mu, double time_s, double* acceleration = nullptr) {
  PairProps pp;
  pp.restitution = 0.3;
  pp.friction = mu;
  System s(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.1, {0, 0, -g}));
  const Vec3 n{std::sin(theta), 0, std::cos(theta)};
  const Vec3 down{std::cos(theta), 0, -std::sin(theta)};
  PlaneWall w;
  w.material = 1;
  w.normal = n;
  s.add_plane(w);
  // Start at the static Hertz overlap to avoid an impact.
  s.particles().add(n * r, r, 0, rho);
  s.particles().inv_inertia_1_kg_m2[0] = 0.0;  // rotation locked
  const double settle_s = 0.02;
  s.run(static_cast<long>(settle_s / s.settings().time_step_s));
  const Vec3 x0 = s.particles().position_m[0];
  const double v0 = dot(s.particles().velocity_m_s[0], down);
  s.run(static_cast<long>(time_s / s.settings().time_step_s));
  const double d = dot(s.particles().position_m[0] - x0, down);
  if (acceleration) *acceleration = 2 * (d - v0 * time_s) / (time_s * time_s);
  return d;
}
}  // namespace

TEST_CASE("sphere on an incline sticks when tan(theta) < mu", "[contact][friction]") {
  const double mu = 0.5;
  for (double theta_deg : {10.0, 20.0, 25.0}) {
    const double theta = theta_deg * M_PI / 180;
    REQUIRE(std::tan(theta) < mu);
    const double d = incline_displacement(theta, mu, 0.2);
    INFO("theta = " << theta_deg);
    // Free sliding over 0.2 s would move ~g sin(theta) t^2 / 2 ~ 30 mm; sticking moves less than 0.1 um.
    CHECK(std::abs(d) < 1e-7);
  }
}

TEST_CASE("sphere on an incline slides with a = g (sin theta - mu cos theta) within 2%", "[contact][friction]") {
  const double mu = 0.3;
  for (double theta_deg : {25.0, 35.0, 45.0}) {
    const double theta = theta_deg * M_PI / 180;
    REQUIRE(std::tan(theta) > mu);
    double a;
    incline_displacement(theta, mu, 0.1, &a);
    INFO("theta = " << theta_deg);
    CHECK(a == Approx(g * (std::sin(theta) - mu * std::cos(theta))).epsilon(0.02));
  }
}

TEST_CASE("static and dynamic friction: a sliding contact slides at mu_d", "[contact][friction]") {
  // tan(30 deg) = 0.577 lies between mu_d = 0.4 and mu_s = 0.7: a block at rest stays at rest...
  const double theta = 30 * M_PI / 180;
  PairProps pp;
  pp.restitution = 0.3;
  pp.friction = 0.7;
  pp.dynamic_friction = 0.4;
  System s(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.1, {0, 0, -g}));
  const Vec3 n{std::sin(theta), 0, std::cos(theta)}, down{std::cos(theta), 0, -std::sin(theta)};
  PlaneWall w;
  w.material = 1;
  w.normal = n;
  s.add_plane(w);
  s.particles().add(n * r, r, 0, rho);
  s.particles().inv_inertia_1_kg_m2[0] = 0.0;
  s.run(static_cast<long>(0.02 / s.settings().time_step_s));
  const Vec3 x0 = s.particles().position_m[0];
  s.run(static_cast<long>(0.05 / s.settings().time_step_s));
  CHECK(std::abs(dot(s.particles().position_m[0] - x0, down)) < 1e-7);
  // ...but once pushed into sliding it keeps sliding and accelerates at g (sin - mu_d cos).
  s.particles().velocity_m_s[0] += 0.05 * down;
  s.run(static_cast<long>(0.005 / s.settings().time_step_s));
  const double v1 = dot(s.particles().velocity_m_s[0], down);
  const double t = 0.05;
  s.run(static_cast<long>(t / s.settings().time_step_s));
  const double v2 = dot(s.particles().velocity_m_s[0], down);
  CHECK((v2 - v1) / t == Approx(g * (std::sin(theta) - 0.4 * std::cos(theta))).epsilon(0.02));
}

namespace {
// A sphere rolling without slip on a horizontal plane at speed v0; returns the distance travelled
// until it stops (or after max_time_s) and its final speed.
double rolling_distance(double mu_r, double v0, double max_time_s, double* final_speed,
                        const char* rolling_model = "epsd") {
  PairProps pp;
  pp.restitution = 0.3;
  pp.friction = 0.8;
  pp.rolling = mu_r;
  pp.rolling_model = rolling_model;
  System s(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.1, {0, 0, -g}));
  PlaneWall w;
  w.material = 1;
  s.add_plane(w);
  const double m = rho * 4.0 / 3.0 * M_PI * r * r * r;
  const double E_eff = 1.0 / (2 * (1 - nu * nu) / E);
  const double d_static = std::pow(m * g / (4.0 / 3.0 * E_eff * std::sqrt(r)), 2.0 / 3.0);
  s.particles().add({0, 0, r - d_static}, r, 0, rho);
  s.run(static_cast<long>(0.01 / s.settings().time_step_s));
  s.particles().velocity_m_s[0] = {v0, 0, 0};
  s.particles().angular_velocity_rad_s[0] = {0, v0 / r, 0};  // rolling in +x: w_y = v / r
  const double x0 = s.particles().position_m[0].x;
  const long steps = static_cast<long>(max_time_s / s.settings().time_step_s);
  for (long k = 0; k < steps; ++k) {
    s.step();
    if (s.particles().velocity_m_s[0].x <= 0) break;
  }
  *final_speed = s.particles().velocity_m_s[0].x;
  return s.particles().position_m[0].x - x0;
}
}  // namespace

TEST_CASE("EPSD rolling resistance stops a rolling sphere within 10% of v0^2 / (2 (5/7) mu_r g)", "[contact][rolling]") {
  for (const char* model : {"epsd", "epsd2"})
  for (double mu_r : {0.05, 0.2}) {
    const double v0 = 0.05;
    double v_end;
    const double d = rolling_distance(mu_r, v0, 1.0, &v_end, model);
    // Constant resisting torque mu_r R F_n about the contact: a = -mu_r g R^2 m / (I + m R^2) = -(5/7) mu_r g.
    const double expected = v0 * v0 / (2 * (5.0 / 7.0) * mu_r * g);
    INFO("model " << model << ", mu_r = " << mu_r);
    CHECK(d == Approx(expected).epsilon(0.10));
    CHECK(v_end <= 1e-3 * v0);
  }
}

TEST_CASE("without rolling resistance a rolling sphere rolls on", "[contact][rolling]") {
  const double v0 = 0.05;
  double v_end;
  const double d = rolling_distance(0.0, v0, 0.2, &v_end);
  CHECK(v_end == Approx(v0).epsilon(0.01));
  CHECK(d == Approx(v0 * 0.2).epsilon(0.02));
}

namespace {
// Two equal spheres of radius R pressed to overlap d, counter-rotating at w about x, with rolling
// friction mu_r of `model`: the contact the EPSD tests step by hand.
struct RollingContact {
  MaterialTable table;
  ContactGeometry g;
  const PairLaw& law() const { return table.pair(0, 0); }
};
RollingContact rolling_contact(const char* model, double R, double d, double mu_r, double w) {
  PairProps pp;
  pp.restitution = 0.5;
  pp.rolling = mu_r;
  pp.rolling_model = model;
  RollingContact c{one_material_table(E, nu, rho, pp), {}};
  c.g.normal = {0, 0, 1};
  c.g.overlap_m = d;
  c.g.radius_eff_m = R / 2;
  c.g.mass_eff_kg = rho * 4.0 / 3.0 * M_PI * R * R * R / 2;
  c.g.relative_spin_rad_s = {w, 0, 0};
  return c;
}
}  // namespace

TEST_CASE("EPSD rolling stiffness: epsd 2.25 k_n mu_r^2 R*^2, epsd2 k_t R*^2, both capped at mu_r R* F_n", "[contact][rolling]") {
  // Two equal spheres pressed to overlap d and counter-rotating at a small rate w for one step: the
  // spring torque is k_r w dt (elastic regime), and a large rotation saturates at mu_r R* F_n.
  const double R = 1e-3, d = 2e-6, mu_r = 0.1, dt = 1e-6, w = 1e-3;
  for (const char* model : {"epsd", "epsd2"}) {
    RollingContact c = rolling_contact(model, R, d, mu_r, w);
    const PairLaw& law = c.law();
    ContactGeometry& g = c.g;
    ContactHistory h;
    ContactForce f;
    REQUIRE(contact_force(law, g, h, dt, f));
    const double a = std::sqrt(g.radius_eff_m * d);
    const double E_star = E / (2 * (1 - nu * nu));
    const double G_star = 1.0 / (2 * 2 * (2 - nu) * (1 + nu) / E);
    const double k_n = 4.0 / 3.0 * E_star * a, k_t = 8 * G_star * a;
    const double R2 = g.radius_eff_m * g.radius_eff_m;
    const double k_r = std::string(model) == "epsd2" ? k_t * R2 : 2.25 * k_n * mu_r * mu_r * R2;
    INFO("model " << model);
    CHECK(-f.rolling_torque_Nm.x == Approx(k_r * w * dt).epsilon(1e-9));
    CHECK(f.rolling_torque_Nm.y == 0.0);
    // Mobilised: a rotation far beyond cap / k_r gives exactly the cap.
    h = ContactHistory{};
    g.relative_spin_rad_s = {1e6, 0, 0};
    REQUIRE(contact_force(law, g, h, dt, f));
    CHECK(std::abs(f.rolling_torque_Nm.x) == Approx(mu_r * g.radius_eff_m * std::abs(f.normal_force_N)).epsilon(1e-9));
  }
  // epsd2's spring is k_t / (2.25 k_n mu_r^2) = 6 G* / (2.25 E* mu_r^2) ~ 57x stiffer at mu_r 0.1, nu 0.25.
}

TEST_CASE("EPSD rolling dissipation: nothing while the spring loads, the limit torque times the rotation beyond it after",
          "[contact][rolling][wear]") {
  // Two spheres at a fixed overlap (constant F_n) counter-rotating at a constant rate w. The spring
  // torque grows as k_r w t up to the cap M = mu_r R* F_n, reached at theta_e = M / k_r; an
  // elastic-perfectly-plastic spring dissipates nothing before that and M (theta - theta_e) after
  // it. The stored M^2 / (2 k_r) is not dissipated, and unloading gives it back (nothing counted).
  const double R = 1e-3, d = 2e-6, mu_r = 0.1, dt = 1e-6, w = 2.0;
  RollingContact c = rolling_contact("epsd", R, d, mu_r, w);
  const PairLaw& law = c.law();
  ContactGeometry& g = c.g;
  ContactHistory h;
  ContactForce f;
  REQUIRE(contact_force(law, g, h, dt, f));
  const double k_r = std::abs(f.rolling_torque_Nm.x) / (w * dt);  // elastic first step (tested above)
  const double cap = mu_r * g.radius_eff_m * std::abs(f.normal_force_N);
  const double theta_e = cap / k_r;
  const int steps_elastic = static_cast<int>(theta_e / (w * dt)) - 1, steps = 4 * steps_elastic;
  REQUIRE(steps_elastic > 10);
  double loading = f.rolling_dissipated_J;
  for (int n = 1; n < steps_elastic; ++n) {
    REQUIRE(contact_force(law, g, h, dt, f));
    loading += f.rolling_dissipated_J;
  }
  CHECK(loading == 0.0);
  double total = loading;
  for (int n = steps_elastic; n < steps; ++n) {
    REQUIRE(contact_force(law, g, h, dt, f));
    CHECK(f.rolling_dissipated_J >= 0.0);
    total += f.rolling_dissipated_J;
  }
  const double theta = steps * w * dt;
  CHECK(total == Approx(cap * (theta - theta_e)).epsilon(1e-6));
  // Turning back unloads the spring elastically: nothing is dissipated until it reaches -cap.
  g.relative_spin_rad_s = {-w, 0, 0};
  double unloading = 0;
  for (int n = 0; n < steps_elastic; ++n) {
    REQUIRE(contact_force(law, g, h, dt, f));
    unloading += f.rolling_dissipated_J;
  }
  CHECK(unloading == 0.0);
}

TEST_CASE("rolling_model accepts epsd and epsd2 and names the field otherwise", "[contact][rolling][config]") {
  PairProps pp;
  pp.rolling = 0.1;
  pp.rolling_model = "epsd3";
  CHECK_THROWS_WITH(one_material_table(E, nu, rho, pp), Catch::Contains("rolling_model") && Catch::Contains("epsd2"));
}

namespace {
// A sphere squeezed between a fixed plate (the pin's face, on top) and a plate sliding under it at
// v (the disc), no gravity. It rolls without slipping: centre at v/2, spin v/(2R). Each contact's
// EPSD torque mu_r R F_n opposes the spin (sphere-wall: R* = R), and the tangential forces at the
// two contacts (equal and opposite, the centre does not accelerate) act at the lever arm R - delta
// (delta the overlap) and must balance both torques: 2 (R - delta) F_t = 2 mu_r R F_n, so the fixed
// plate is dragged with F_t / F_n = mu_r R / (R - delta) whatever the sliding friction (as long as
// it exceeds that). This is why the pin slice's cof follows the rolling
// friction, not the grains' sliding friction (docs/pin_on_disc.md).
struct RolledBetweenPlates {
  double drag_over_load, centre_speed_m_s, normal_force_N;
};
const double kOverlap = 0.01 * r;
RolledBetweenPlates roll_between_plates(double mu, double mu_r, double v) {
  const double overlap = kOverlap;
  PairProps pp;
  pp.restitution = 0.5;
  pp.friction = mu;
  pp.rolling = mu_r;
  System s(one_material_table(E, nu, rho, pp, 2e11), settings_for(r, E, nu, rho, 0.1));
  PlaneWall disc;
  disc.material = 1;
  disc.surface_velocity_m_s = {v, 0, 0};
  s.add_plane(disc);
  PlaneWall pin;
  pin.material = 1;
  pin.point_m = {0, 0, 2 * (r - overlap)};
  pin.normal = {0, 0, -1};
  pin.measure_force = true;
  const int top = s.add_plane(pin);
  s.particles().add({0, 0, r - overlap}, r, 0, rho);
  const double dt = s.settings().time_step_s;
  s.run(static_cast<long>(0.05 / dt));  // the rolling springs load to their cap
  const double x0 = s.particles().position_m[0].x;
  const long steps = static_cast<long>(0.05 / dt);
  Vec3 force_sum;
  s.run(steps, [&](long) { force_sum = force_sum + s.plane_force_N(top); });
  const double fz = std::abs(force_sum.z) / steps;
  return {std::abs(force_sum.x) / std::abs(force_sum.z), (s.particles().position_m[0].x - x0) / (steps * dt), fz};
}
}  // namespace

TEST_CASE("a sphere rolled between a fixed and a sliding plate drags the fixed one with mu_r F_n, not mu F_n",
          "[contact][rolling]") {
  const double v = 0.01;
  for (double mu_r : {0.1, 0.4}) {
    for (double mu : {0.5, 0.9}) {
      INFO("mu_r = " << mu_r << ", mu = " << mu);
      const RolledBetweenPlates got = roll_between_plates(mu, mu_r, v);
      CHECK(got.normal_force_N > 0);
      CHECK(got.drag_over_load == Approx(mu_r * r / (r - kOverlap)).epsilon(0.002));
      CHECK(got.centre_speed_m_s == Approx(v / 2).epsilon(0.02));
    }
  }
  // Without rolling resistance nothing drags the fixed plate.
  CHECK(roll_between_plates(0.5, 0.0, v).drag_over_load < 1e-3);
}
