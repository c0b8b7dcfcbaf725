#pragma once
// One particle-wall contact, the inner step of the plane, cylinder and mesh passes
// (wall_forces.cpp, mesh_contact_slots.cpp). Inline, and internal to engine/system/: the walls
// use the same contact law as particle pairs with R* = r and m* = m (docs/engine.md).
#include <algorithm>
#include <cstddef>

#include "engine/contact/contact_force.hpp"
#include "engine/particles/particles.hpp"
#include "engine/system/system.hpp"

namespace regocal {

// The particle-wall contact geometry for a wall point moving at `wall_velocity` (no wall rotation);
// `arm_m` is the lever arm of the tangential force about the particle's centre.
[[gnu::always_inline]] inline ContactGeometry wall_geometry(const Particles& p, std::size_t i, const PairLaw& law,
                                                            const Vec3& normal, double overlap, const Vec3& wall_velocity,
                                                            double& arm_m) {
  ContactGeometry g;
  g.normal = normal;
  g.overlap_m = overlap;
  arm_m = p.radius_m[i] - std::max(overlap, 0.0);
  g.relative_velocity_m_s = p.velocity_m_s[i] - arm_m * cross(p.angular_velocity_rad_s[i], normal) - wall_velocity;
  g.relative_spin_rad_s = p.angular_velocity_rad_s[i];
  g.radius_eff_m = p.radius_m[i];
  g.mass_eff_kg = 1.0 / p.inv_mass_1_kg[i];
  if (uses_rolling_inertia(law)) g.rolling_inertia_kg_m2 = solid_sphere_rolling_inertia_kg_m2(g.mass_eff_kg, p.radius_m[i]);
  return g;
}

// A wall contact's force on the particle and the relative velocity of its contact point.
struct WallContact {
  ContactForce force;
  Vec3 relative_velocity_m_s;
};

// The contact of particle i with a wall at `overlap_m` along `normal`: when in contact, adds its
// force and torque to `force_N` and `torque_N_m`, counts it in `tally`, fills `out` and returns
// true; otherwise returns false (contact_force has cleared the history).
[[gnu::always_inline]] inline bool add_wall_contact(const Particles& p, std::size_t i, const PairLaw& law, const Vec3& normal,
                                                    double overlap_m, const Vec3& wall_velocity_m_s, ContactHistory& h,
                                                    double dt_s, Vec3& force_N, Vec3& torque_N_m, StepStats& tally,
                                                    WallContact& out) {
  double arm_m;
  const ContactGeometry geo = wall_geometry(p, i, law, normal, overlap_m, wall_velocity_m_s, arm_m);
  if (!contact_force(law, geo, h, dt_s, out.force)) return false;
  ++tally.contacts;
  tally.max_overlap_ratio = std::max(tally.max_overlap_ratio, overlap_m / p.radius_m[i]);
  force_N += out.force.force_N;
  torque_N_m += out.force.rolling_torque_Nm - arm_m * cross(normal, out.force.tangential_force_N);
  out.relative_velocity_m_s = geo.relative_velocity_m_s;
  return true;
}

// The loop of the mesh step of force pass 2 (planes and cylinders stage their contacts in blocks
// instead: wall_forces.cpp, System::wall_pass): an orphaned `omp for schedule(static) nowait` over
// the particles (System::compute_forces says why that keeps each particle's sum in order), with the
// particle's force and torque summed in registers by `add(i, force_N, torque_N_m)` and stored
// once. A template, so that `add` is inlined: no call per particle or contact.
template <class AddContacts>
[[gnu::always_inline]] inline void for_each_particle_sum(Particles& p, AddContacts&& add) {
  const std::size_t n = p.size();
#pragma omp for schedule(static) nowait
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 f = p.force_N[i], t = p.torque_N_m[i];
    add(i, f, t);
    p.force_N[i] = f;
    p.torque_N_m[i] = t;
  }
}

}  // namespace regocal
