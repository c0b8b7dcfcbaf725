#pragma once
// Particle state as structure-of-arrays: the hot loops stream through one field at a time.
// Spheres only: orientation is not tracked (it does not enter any force of a sphere).
#include <cstdint>
#include <vector>

#include "engine/core/vec3.hpp"

namespace regocal {

// Solid sphere: I = 2/5 m r^2 about its centre. About a point of its surface (parallel axes) it is
// I + m r^2 = (1 + 2/5) m r^2, the per-sphere rolling inertia of Ai et al. (2011) used by the
// viscous part of EPSD rolling. The factor is named once, here.
inline constexpr double kSolidSphereInertiaFactor = 2.0 / 5.0;
inline double solid_sphere_inertia_kg_m2(double mass_kg, double radius_m) {
  return kSolidSphereInertiaFactor * mass_kg * radius_m * radius_m;
}
inline double solid_sphere_rolling_inertia_kg_m2(double mass_kg, double radius_m) {
  return (1.0 + kSolidSphereInertiaFactor) * mass_kg * radius_m * radius_m;
}

struct Particles {
  std::vector<Vec3> position_m;
  std::vector<Vec3> velocity_m_s;
  std::vector<Vec3> angular_velocity_rad_s;
  std::vector<Vec3> force_N;
  std::vector<Vec3> torque_N_m;
  std::vector<double> radius_m;
  std::vector<double> inv_mass_1_kg;
  std::vector<double> inv_inertia_1_kg_m2;  // solid sphere: solid_sphere_inertia_kg_m2
  std::vector<std::uint16_t> material;
  std::vector<std::uint32_t> id;  // stable across re-ordering and removal (output, history)

  std::size_t size() const { return radius_m.size(); }
  double mass_kg(std::size_t i) const { return 1.0 / inv_mass_1_kg[i]; }
  void add(const Vec3& position, double radius, int material_index, double density_kg_m3);
  // Re-orders (and drops) particles: new particle k is old particle order[k].
  void permute(const std::vector<std::uint32_t>& order);
};

// Kinetic energy (translational + rotational) [J].
double kinetic_energy_J(const Particles& p);

}  // namespace regocal
