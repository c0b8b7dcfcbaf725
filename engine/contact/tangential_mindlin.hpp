#pragma once
// Mindlin tangential spring with history and a Coulomb limit (seed eq 2.40 simplified to the
// no-slip stiffness, as LIGGGHTS `tangential history`):
//   xi   <- xi rotated into the current tangent plane, keeping its length; xi += v_t dt
//   F_t   = -S_t xi - c_t v_t,   S_t = 8 G* a
//   stick while |F_t| <= mu_s F;  slide at |F_t| = mu_d F, with xi rescaled so that the spring and
//   the dashpot together give exactly the limit force (LAMMPS gran/hertz/history does the same).
#include <cmath>

#include "engine/core/vec3.hpp"

namespace regocal {

// Returns the tangential force on this particle. `sliding` carries the stick/slip state between
// steps so that a sliding contact keeps sliding at mu_d until the spring force drops below it.
inline Vec3 mindlin_tangential_force_N(Vec3& spring_m, bool& sliding, const Vec3& normal,
                                       const Vec3& tangential_velocity_m_s, double dt_s, double stiffness_N_m,
                                       double damping_N_s_m, double normal_force_for_friction_N,
                                       double static_friction, double dynamic_friction) {
  // Rotate the stored displacement into the current tangent plane; keep its length.
  const double old_len2 = norm2(spring_m);
  spring_m -= dot(spring_m, normal) * normal;
  const double new_len2 = norm2(spring_m);
  if (new_len2 > 0 && new_len2 != old_len2) spring_m *= std::sqrt(old_len2 / new_len2);
  spring_m += dt_s * tangential_velocity_m_s;

  Vec3 force = (-stiffness_N_m) * spring_m - damping_N_s_m * tangential_velocity_m_s;
  const double limit_static = static_friction * normal_force_for_friction_N;
  const double limit_dynamic = dynamic_friction * normal_force_for_friction_N;
  const double f2 = norm2(force);
  const double limit = sliding ? limit_dynamic : limit_static;
  if (f2 > limit * limit) {  // squared: the square root is only paid when the contact slides
    sliding = true;
    const double f = std::sqrt(f2);
    if (f > 0) force *= limit_dynamic / f;
    // Spring consistent with the limited force: S_t xi = -(F_t + c_t v_t).
    spring_m = stiffness_N_m > 0 ? (-1.0 / stiffness_N_m) * (force + damping_N_s_m * tangential_velocity_m_s) : Vec3{};
  } else {
    sliding = false;
  }
  return force;
}

}  // namespace regocal
