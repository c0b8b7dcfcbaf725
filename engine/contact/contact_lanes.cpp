// The particle-particle contact law on four contacts at once: the operations of the scalar law
// (contact_force.hpp, hertz_mindlin.hpp, jkr.hpp, tangential_mindlin.hpp, rolling_epsd.hpp) and of
// the pair geometry in pair_forces.cpp, in their order, on four lanes. Branches of the scalar code
// become selects; a lane the scalar law would send down a path not taken here is marked irregular
// (contact_lanes.hpp).
#include "engine/contact/contact_lanes.hpp"

#include <array>
#include <cmath>

#include <immintrin.h>

#include "engine/contact/hertz_mindlin.hpp"

namespace regocal {
namespace {

// Four doubles, and a mask of four lanes (all bits set where true), as GCC vector extensions: the
// arithmetic reads like the scalar code and compiles to AVX2 (or to two SSE2 halves on x86-64-v2).
typedef double Lanes4 __attribute__((vector_size(32)));
typedef long long LaneMask4 __attribute__((vector_size(32)));

namespace lanes {

inline Lanes4 splat(double v) { return Lanes4{v, v, v, v}; }
inline Lanes4 sqrt4(Lanes4 a) {
#ifdef __AVX__
  return reinterpret_cast<Lanes4>(_mm256_sqrt_pd(reinterpret_cast<__m256d>(a)));
#else
  const __m128d lo = _mm_sqrt_pd(__m128d{a[0], a[1]}), hi = _mm_sqrt_pd(__m128d{a[2], a[3]});
  return Lanes4{lo[0], lo[1], hi[0], hi[1]};
#endif
}
// |a| by clearing the sign bit (what std::abs does).
inline Lanes4 abs4(Lanes4 a) {
  return reinterpret_cast<Lanes4>(reinterpret_cast<LaneMask4>(a) & LaneMask4{~(1LL << 63), ~(1LL << 63), ~(1LL << 63), ~(1LL << 63)});
}
inline Lanes4 select4(LaneMask4 m, Lanes4 a, Lanes4 b) { return m ? a : b; }
inline LaneMask4 select4(LaneMask4 m, LaneMask4 a, LaneMask4 b) { return (m & a) | (~m & b); }
inline bool any4(LaneMask4 m) { return (m[0] | m[1] | m[2] | m[3]) != 0; }

struct V3 {
  Lanes4 x, y, z;
};
inline V3 operator+(const V3& a, const V3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(const V3& a, const V3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(Lanes4 s, const V3& a) { return {a.x * s, a.y * s, a.z * s}; }  // Vec3's s * a: a.x * s
inline Lanes4 dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(const V3& a, const V3& b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline V3 select3(LaneMask4 m, const V3& a, const V3& b) { return {select4(m, a.x, b.x), select4(m, a.y, b.y), select4(m, a.z, b.z)}; }

}  // namespace lanes

using lanes::select3;
using lanes::select4;
using lanes::V3;

struct Geometry4 {
  V3 normal, relative_velocity, relative_spin;
  Lanes4 overlap, a_i, a_j, radius_eff, mass_eff;
};

Lanes4 load(const double* c, std::size_t e) {
  Lanes4 v;
  __builtin_memcpy(&v, c + e, sizeof v);
  return v;
}
void store(double* c, std::size_t e, Lanes4 v) { __builtin_memcpy(c + e, &v, sizeof v); }
V3 load3(const double* x, const double* y, const double* z, std::size_t e) { return {load(x, e), load(y, e), load(z, e)}; }
void store3(double* x, double* y, double* z, std::size_t e, const V3& v) {
  store(x, e, v.x);
  store(y, e, v.y);
  store(z, e, v.z);
}

// pair_forces.cpp's ContactGeometry of a pair (the rolling inertia is not needed: lanes_support).
Geometry4 pair_geometry(const ContactLanes& c, std::size_t e) {
  Geometry4 g;
  const Lanes4 r_i = load(c.r_i, e), r_j = load(c.r_j, e);
  const Lanes4 dist = lanes::sqrt4(load(c.dist2, e));
  g.normal = (1.0 / dist) * load3(c.dx, c.dy, c.dz, e);
  g.overlap = r_i + r_j - dist;
  const Lanes4 compressed = select4(g.overlap < 0.0, lanes::splat(0.0), g.overlap);  // std::max(overlap, 0.0)
  g.a_i = r_i - 0.5 * compressed;
  g.a_j = r_j - 0.5 * compressed;
  const V3 w_i = load3(c.wix, c.wiy, c.wiz, e), w_j = load3(c.wjx, c.wjy, c.wjz, e);
  g.relative_velocity = (load3(c.vix, c.viy, c.viz, e) - g.a_i * lanes::cross(w_i, g.normal)) -
                        (load3(c.vjx, c.vjy, c.vjz, e) + g.a_j * lanes::cross(w_j, g.normal));
  g.relative_spin = w_i - w_j;
  g.radius_eff = r_i * r_j / (r_i + r_j);
  g.mass_eff = 1.0 / (load(c.inv_m_i, e) + load(c.inv_m_j, e));
  return g;
}

// jkr_sqrt_contact_radius_from_coefficient_m05's warm start: Halley from the last step's radius, at
// most 6 iterations. `ok` is false on lanes that fail or do not converge (the scalar law then goes on
// to its cold start).
Lanes4 jkr_warm_root(Lanes4 overlap, Lanes4 radius_eff, double c, Lanes4 previous_radius, LaneMask4& ok) {
  const Lanes4 C = c * radius_eff, D = overlap * radius_eff;
  Lanes4 x = lanes::sqrt4(previous_radius);
  LaneMask4 converged = LaneMask4{} != LaneMask4{}, failed = converged;
  for (int it = 0; it < 6; ++it) {
    const LaneMask4 active = ~converged & ~failed;
    if (!lanes::any4(active)) break;
    const Lanes4 x2 = x * x, x3 = x2 * x;
    const Lanes4 g = x3 * x - C * x - D, gp = 4.0 * x3 - C, gpp = 12.0 * x2;
    const Lanes4 den = gp * gp - 0.5 * g * gpp;
    const LaneMask4 fails = active & ~((gp > 0.0) & (den > 0.0));
    const LaneMask4 steps = active & ~fails;
    const Lanes4 step = g * gp / den;
    const Lanes4 error_coefficient = lanes::abs4(3.0 * gpp * gpp - 48.0 * x * gp);
    const Lanes4 next = x - step;
    const LaneMask4 now_converged = error_coefficient * (lanes::abs4(step) * step * step) <= 6e-15 * next * (gp * gp);
    x = select4(steps, next, x);
    converged = select4(steps, now_converged, converged);
    failed |= fails;
  }
  ok = converged & (x > 0.0);
  return x;
}

// mindlin_tangential_force_N on four lanes; `sliding` is 1.0 or 0.0 per lane.
V3 tangential_force(V3& spring, Lanes4& sliding, const V3& normal, const V3& v_t, double dt_s, Lanes4 stiffness,
                    Lanes4 damping, Lanes4 friction_normal, double static_friction, double dynamic_friction) {
  const Lanes4 old_len2 = lanes::dot(spring, spring);
  spring = spring - lanes::dot(spring, normal) * normal;
  const Lanes4 new_len2 = lanes::dot(spring, spring);
  const LaneMask4 rescale = (new_len2 > 0.0) & (new_len2 != old_len2);
  // (The scalar code takes this square root only where it rescales; the other lanes discard it.)
  spring = select3(rescale, lanes::sqrt4(old_len2 / new_len2) * spring, spring);
  spring = spring + lanes::splat(dt_s) * v_t;

  V3 force = (-stiffness) * spring - damping * v_t;
  const Lanes4 limit_static = static_friction * friction_normal;
  const Lanes4 limit_dynamic = dynamic_friction * friction_normal;
  const Lanes4 f2 = lanes::dot(force, force);
  const Lanes4 limit = select4(sliding != 0.0, limit_dynamic, limit_static);
  const LaneMask4 slides = f2 > limit * limit;
  const Lanes4 f = lanes::sqrt4(f2);
  const V3 limited = select3(f > 0.0, (limit_dynamic / f) * force, force);
  const V3 consistent = select3(stiffness > 0.0, (-1.0 / stiffness) * (limited + damping * v_t), V3{});
  force = select3(slides, limited, force);
  spring = select3(slides, consistent, spring);
  sliding = select4(slides, lanes::splat(1.0), lanes::splat(0.0));
  return force;
}

// rolling_torque_Nm + epsd_rolling_torque_Nm without the viscous part (lanes_support).
V3 rolling_torque(const PairLaw& law, const Geometry4& g, V3& spring_torque, double dt_s, Lanes4 contact_radius,
                  Lanes4 tangential_stiffness, Lanes4 friction_normal) {
  if (law.rolling == RollingModel::None || !(law.rolling_friction > 0)) return V3{};
  const double mu_r = law.rolling_friction;
  const V3 roll = g.relative_spin - lanes::dot(g.relative_spin, g.normal) * g.normal;
  const Lanes4 r2 = g.radius_eff * g.radius_eff;
  const Lanes4 k_r = law.rolling == RollingModel::Epsd2
                         ? tangential_stiffness * r2
                         : 2.25 * ((4.0 / 3.0) * law.effective_youngs_Pa * contact_radius) * mu_r * mu_r * r2;
  spring_torque = spring_torque - lanes::dot(spring_torque, g.normal) * g.normal;
  spring_torque = spring_torque - (k_r * dt_s) * roll;
  const Lanes4 cap = mu_r * g.radius_eff * lanes::abs4(friction_normal);
  const Lanes4 mag2 = lanes::dot(spring_torque, spring_torque);
  const LaneMask4 capped = mag2 > cap * cap;
  spring_torque = select3(capped, (cap / lanes::sqrt4(mag2)) * spring_torque, spring_torque);
  return spring_torque;
}

// A wall contact's geometry from its staged normal and overlap (wall_contact.hpp, wall_geometry):
// lever arm r - max(overlap, 0), contact point velocity minus the wall's, R* = r, m* = m.
Geometry4 wall_geometry(const ContactLanes& c, std::size_t e) {
  Geometry4 g;
  g.normal = load3(c.nx, c.ny, c.nz, e);
  g.overlap = load(c.overlap, e);
  const Lanes4 r = load(c.r_i, e);
  g.a_i = r - select4(g.overlap < 0.0, lanes::splat(0.0), g.overlap);  // std::max(overlap, 0.0)
  g.a_j = g.a_i;  // (no second body)
  const V3 w = load3(c.wix, c.wiy, c.wiz, e);
  g.relative_velocity = load3(c.vix, c.viy, c.viz, e) - g.a_i * lanes::cross(w, g.normal) - load3(c.vjx, c.vjy, c.vjz, e);
  g.relative_spin = w;
  g.radius_eff = r;
  g.mass_eff = 1.0 / load(c.inv_m_i, e);
  return g;
}

// contact_force() on four lanes of geometry g (entries e..e+3), then the torques on both bodies
// (pair_forces.cpp; a wall's is the first): writes the outputs and the updated histories.
void four_contacts(const PairLaw& law, double dt_s, const Geometry4& g, ContactLanes& c, std::size_t e) {
  LaneMask4 regular = (load(c.has_history, e) != 0.0) & (g.overlap > 0.0);

  // Normal sub-model, elastic part (elastic_normal).
  Lanes4 a, elastic_N, jkr_a = load(c.jkr_a, e);
  if (uses_jkr(law)) {
    LaneMask4 solved;
    const Lanes4 x = jkr_warm_root(g.overlap, g.radius_eff, law.jkr_radius_coefficient_sqrt_m, jkr_a, solved);
    regular &= solved;
    a = x * x;
    jkr_a = a;
    elastic_N = a * ((4.0 / 3.0) * law.effective_youngs_Pa * (g.overlap + law.jkr_radius_coefficient_sqrt_m * x) -
                     4.0 * law.jkr_adhesion_coefficient_N_m1_5 * x);
  } else {
    a = lanes::sqrt4(g.radius_eff * g.overlap);
    elastic_N = (4.0 / 3.0) * law.effective_youngs_Pa * a * g.overlap;
  }

  // Damping, friction load, tangential and rolling (contact_force).
  const Lanes4 v_n = lanes::dot(g.relative_velocity, g.normal);
  const Lanes4 c_n = -2.0 * kSqrt5over6 * law.damping_beta * lanes::sqrt4(2.0 * law.effective_youngs_Pa * a * g.mass_eff);
  const Lanes4 normal_N = elastic_N - c_n * v_n;
  const Lanes4 friction_normal_N =
      uses_jkr(law) ? lanes::abs4(elastic_N + 2.0 * (3.0 * M_PI * law.surface_energy_J_m2 * g.radius_eff))
                    : lanes::abs4(normal_N);
  const V3 v_t = g.relative_velocity - v_n * g.normal;
  const Lanes4 tangential_stiffness = 8.0 * law.effective_shear_Pa * a;
  const Lanes4 c_t = c_n * law.tangential_damping_scale;
  V3 spring = load3(c.sx, c.sy, c.sz, e);
  Lanes4 sliding = load(c.sliding, e);
  const V3 f_t = tangential_force(spring, sliding, g.normal, v_t, dt_s, tangential_stiffness, c_t, friction_normal_N,
                                  law.static_friction, law.dynamic_friction);
  V3 spring_torque = load3(c.mx, c.my, c.mz, e);
  const V3 rolling = rolling_torque(law, g, spring_torque, dt_s, a, tangential_stiffness, friction_normal_N);
  const V3 force = normal_N * g.normal + f_t;

  // The torques (pair_forces.cpp; add_wall_contact with the arm a_i).
  const V3 n_x_ft = lanes::cross(g.normal, f_t);
  const V3 minus_rolling{-rolling.x, -rolling.y, -rolling.z};
  store3(c.fx, c.fy, c.fz, e, force);
  store3(c.tix, c.tiy, c.tiz, e, rolling - g.a_i * n_x_ft);
  store3(c.tjx, c.tjy, c.tjz, e, minus_rolling - g.a_j * n_x_ft);
  const Lanes4 r_i = load(c.r_i, e), r_j = load(c.r_j, e);
  store(c.overlap_ratio, e, g.overlap / select4(r_j < r_i, r_j, r_i));  // std::min(r_i, r_j)
  store3(c.sx, c.sy, c.sz, e, spring);
  store3(c.mx, c.my, c.mz, e, spring_torque);
  store(c.jkr_a, e, jkr_a);
  store(c.sliding, e, sliding);
  for (int l = 0; l < 4; ++l) c.regular[e + l] = regular[l] != 0 ? 1 : 0;
}

}  // namespace

namespace {
// The staged columns (inputs and histories, of pairs and of walls).
auto staged_columns(ContactLanes& c) {
  return std::array{c.dx,  c.dy,  c.dz,  c.dist2, c.nx,  c.ny,  c.nz,  c.overlap, c.r_i,   c.r_j,   c.inv_m_i,
                    c.inv_m_j, c.vix, c.viy, c.viz, c.vjx, c.vjy, c.vjz, c.wix, c.wiy, c.wiz, c.wjx,
                    c.wjy, c.wjz, c.sx,  c.sy,  c.sz,  c.mx,  c.my,  c.mz,  c.jkr_a, c.sliding, c.has_history};
}
}  // namespace

void ContactLanes::pad() {
  for (std::size_t e = count; e % 4 != 0; ++e)
    for (double* c : staged_columns(*this)) c[e] = c[count - 1];
}

void contact_force_lanes(const PairLaw& law, double dt_s, ContactLanes& c) {
  for (std::size_t e = 0; e < c.count; e += 4) four_contacts(law, dt_s, pair_geometry(c, e), c, e);
}

void wall_contact_force_lanes(const PairLaw& law, double dt_s, ContactLanes& c) {
  for (std::size_t e = 0; e < c.count; e += 4) four_contacts(law, dt_s, wall_geometry(c, e), c, e);
}

}  // namespace regocal
