// The plane and cylinder steps of force pass 2 (see System::compute_forces), and the serial sum of
// the measured plane forces. Each wall of a kind in turn, per particle, in wall order.
#include "engine/system/system.hpp"
#include "engine/system/wall_contact.hpp"

namespace regocal {

namespace {

// The gap (negative: overlap) and contact normal of a sphere and a wall, one signature for both
// kinds; false when the wall cannot touch it (behind a plane, outside a finite plate, well inside
// the tube: see plane.hpp and cylinder.hpp). Gaps beyond reach_m need not be exact.
inline bool wall_gap(const PlaneWall& w, const Vec3& center, double radius, double /*reach_m*/, double& gap_m, Vec3& normal) {
  normal = w.normal;
  return plane_gap(w, center, radius, gap_m);
}
inline bool wall_gap(const CylinderWall& w, const Vec3& center, double radius, double reach_m, double& gap_m, Vec3& normal) {
  return cylinder_gap(w, center, radius, gap_m, normal, reach_m);
}

// True when particle i may touch wall w (within the adhesive range, or still touching from the
// last step); otherwise clears its history with that wall (written only when there is something
// to clear).
template <class Wall>
[[gnu::always_inline]] inline bool may_touch(const Wall& w, const Particles& p, std::size_t i, double range_m,
                                             ContactHistory& h, double& gap_m, Vec3& normal) {
  // (Written as the negation of the skip test, so that a NaN gap goes on to the contact as before.)
  if (!wall_gap(w, p.position_m[i], p.radius_m[i], range_m, gap_m, normal) || (gap_m >= range_m && !h.touching)) {
    if (h.touching) h = ContactHistory{};
    return false;
  }
  return true;
}

}  // namespace

void System::add_plane_forces(StepStats& tally) {
  if (planes_.empty()) return;  // the same for every thread: all or none meet the loop
  Particles& p = particles_;
  const double dt = settings_.time_step_s;
  for_each_particle_sum(p, [&](std::size_t i, Vec3& f, Vec3& t) {
    for (std::size_t w = 0; w < planes_.size(); ++w) {
      const PlaneWall& pw = planes_[w];
      Vec3* store = pw.measure_force ? &plane_particle_force_[w][i] : nullptr;
      double gap;
      Vec3 normal;
      WallContact c;
      const bool touching =
          may_touch(pw, p, i, range_m_, plane_history_[w][i], gap, normal) &&
          add_wall_contact(p, i, materials_.pair(p.material[i], pw.material), normal, -gap,
                           pw.velocity_m_s + pw.surface_velocity_m_s, plane_history_[w][i], dt, f, t, tally, c);
      if (store) *store = touching ? -c.force.force_N : Vec3{};
    }
  });
}

void System::add_cylinder_forces(StepStats& tally) {
  if (cylinders_.empty()) return;
  Particles& p = particles_;
  const double dt = settings_.time_step_s;
  for_each_particle_sum(p, [&](std::size_t i, Vec3& f, Vec3& t) {
    for (std::size_t w = 0; w < cylinders_.size(); ++w) {
      const CylinderWall& cw = cylinders_[w];
      double gap;
      Vec3 normal;
      WallContact c;
      if (may_touch(cw, p, i, range_m_, cylinder_history_[w][i], gap, normal)) {
        add_wall_contact(p, i, materials_.pair(p.material[i], cw.material), normal, -gap, cw.velocity_m_s,
                         cylinder_history_[w][i], dt, f, t, tally, c);
      }
    }
  });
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
