#include "engine/particles/particles.hpp"

#include <cmath>

namespace regocal {

void Particles::add(const Vec3& position, double radius, int material_index, double density_kg_m3) {
  const double mass = density_kg_m3 * (4.0 / 3.0) * M_PI * radius * radius * radius;
  position_m.push_back(position);
  velocity_m_s.push_back({});
  angular_velocity_rad_s.push_back({});
  force_N.push_back({});
  torque_N_m.push_back({});
  radius_m.push_back(radius);
  inv_mass_1_kg.push_back(1.0 / mass);
  inv_inertia_1_kg_m2.push_back(1.0 / solid_sphere_inertia_kg_m2(mass, radius));
  material.push_back(static_cast<std::uint16_t>(material_index));
  id.push_back(static_cast<std::uint32_t>(id.size() == 0 ? 0 : id.back() + 1));
}

namespace {
template <class T>
void apply_order(std::vector<T>& v, const std::vector<std::uint32_t>& order) {
  std::vector<T> out(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) out[k] = v[order[k]];
  v.swap(out);
}
}  // namespace

void Particles::permute(const std::vector<std::uint32_t>& order) {
  apply_order(position_m, order);
  apply_order(velocity_m_s, order);
  apply_order(angular_velocity_rad_s, order);
  apply_order(force_N, order);
  apply_order(torque_N_m, order);
  apply_order(radius_m, order);
  apply_order(inv_mass_1_kg, order);
  apply_order(inv_inertia_1_kg_m2, order);
  apply_order(material, order);
  apply_order(id, order);
}

double kinetic_energy_J(const Particles& p) {
  double e = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    e += 0.5 * norm2(p.velocity_m_s[i]) / p.inv_mass_1_kg[i] +
         0.5 * norm2(p.angular_velocity_rad_s[i]) / p.inv_inertia_1_kg_m2[i];
  }
  return e;
}

}  // namespace regocal
