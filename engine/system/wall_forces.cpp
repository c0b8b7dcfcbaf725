// The plane and cylinder steps of force pass 2 (see System::compute_forces), and the serial sum of
// the measured plane forces. Each wall of a kind in turn, per particle, in wall order.
#include "engine/system/system.hpp"
#include "engine/system/wall_contact.hpp"

namespace regocal {

void System::add_plane_forces(StepStats& tally) {
  if (planes_.empty()) return;  // the same for every thread: all or none meet the loop
  Particles& p = particles_;
  const std::size_t n = p.size();
  const double dt = settings_.time_step_s;
#pragma omp for schedule(static) nowait
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 f = p.force_N[i], t = p.torque_N_m[i];
    const double r_i = p.radius_m[i];
    for (std::size_t w = 0; w < planes_.size(); ++w) {
      const PlaneWall& pw = planes_[w];
      double gap;
      ContactHistory& h = plane_history_[w][i];
      Vec3* store = pw.measure_force ? &plane_particle_force_[w][i] : nullptr;
      WallContact c;
      if (!plane_gap(pw, p.position_m[i], r_i, gap) || (gap >= range_m_ && !h.touching)) {
        if (h.touching) h = ContactHistory{};  // write only when there is something to clear
        if (store) *store = Vec3{};
        continue;
      }
      const bool touching = add_wall_contact(p, i, materials_.pair(p.material[i], pw.material), pw.normal, -gap,
                                             pw.velocity_m_s + pw.surface_velocity_m_s, h, dt, f, t, tally, c);
      if (store) *store = touching ? -c.force.force_N : Vec3{};
    }
    p.force_N[i] = f;
    p.torque_N_m[i] = t;
  }
}

void System::add_cylinder_forces(StepStats& tally) {
  if (cylinders_.empty()) return;
  Particles& p = particles_;
  const std::size_t n = p.size();
  const double dt = settings_.time_step_s;
#pragma omp for schedule(static) nowait
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 f = p.force_N[i], t = p.torque_N_m[i];
    const double r_i = p.radius_m[i];
    for (std::size_t w = 0; w < cylinders_.size(); ++w) {
      const CylinderWall& cw = cylinders_[w];
      double gap;
      Vec3 normal;
      ContactHistory& h = cylinder_history_[w][i];
      if (!cylinder_gap(cw, p.position_m[i], r_i, gap, normal, range_m_) || (gap >= range_m_ && !h.touching)) {
        if (h.touching) h = ContactHistory{};
        continue;
      }
      WallContact c;
      add_wall_contact(p, i, materials_.pair(p.material[i], cw.material), normal, -gap, cw.velocity_m_s, h, dt, f, t,
                       tally, c);
    }
    p.force_N[i] = f;
    p.torque_N_m[i] = t;
  }
}

void System::sum_plane_forces() {
  for (std::size_t w = 0; w < planes_.size(); ++w) {
    if (!planes_[w].measure_force) continue;
    Vec3 s{};
    for (const Vec3& f : plane_particle_force_[w]) s += f;
    plane_force_[w] = s;
  }
}

}  // namespace regocal
