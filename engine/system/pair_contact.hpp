#pragma once
// The geometry of one particle pair, the inner step of the pair pass (pair_forces.cpp) when a pair
// goes through the scalar contact law. The four-lane kernel (engine/contact/contact_lanes.cpp)
// performs the same operations in the same order; tests/engine/contact_lanes_test.cpp compares the
// two through this function.
#include <algorithm>
#include <cmath>
#include <cstddef>

#include "engine/contact/contact_force.hpp"
#include "engine/particles/particles.hpp"

namespace regocal {

// Normal from j towards i, overlap, relative velocity of the contact points (lever arms r - d/2),
// relative spin, R* and m*; the equivalent rolling inertia only when `rolling_inertia` (the viscous
// part of EPSD rolling reads it: uses_rolling_inertia).
[[gnu::always_inline]] inline ContactGeometry pair_contact_geometry(const Particles& p, std::size_t i, std::size_t j,
                                                                    bool rolling_inertia) {
  const Vec3 d = p.position_m[i] - p.position_m[j];
  const double r_i = p.radius_m[i], r_j = p.radius_m[j], inv_m_i = p.inv_mass_1_kg[i];
  const double dist = std::sqrt(norm2(d));
  ContactGeometry g;
  g.normal = d * (1.0 / dist);
  g.overlap_m = r_i + r_j - dist;
  const double a_i = r_i - 0.5 * std::max(g.overlap_m, 0.0), a_j = r_j - 0.5 * std::max(g.overlap_m, 0.0);
  const Vec3 w_i = p.angular_velocity_rad_s[i], w_j = p.angular_velocity_rad_s[j];
  g.relative_velocity_m_s = (p.velocity_m_s[i] - a_i * cross(w_i, g.normal)) - (p.velocity_m_s[j] + a_j * cross(w_j, g.normal));
  g.relative_spin_rad_s = w_i - w_j;
  g.radius_eff_m = r_i * r_j / (r_i + r_j);
  g.mass_eff_kg = 1.0 / (inv_m_i + p.inv_mass_1_kg[j]);  // m_i m_j / (m_i + m_j) in one division
  if (rolling_inertia) {
    const double m_i = 1.0 / inv_m_i, m_j = 1.0 / p.inv_mass_1_kg[j];
    const double ri_i = solid_sphere_rolling_inertia_kg_m2(m_i, r_i), ri_j = solid_sphere_rolling_inertia_kg_m2(m_j, r_j);
    g.rolling_inertia_kg_m2 = ri_i * ri_j / (ri_i + ri_j);
  }
  return g;
}

}  // namespace regocal
