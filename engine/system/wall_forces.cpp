// The plane and cylinder steps of force pass 2 (see System::compute_forces), and the serial sum of
// the measured plane forces. Each wall of a kind in turn, per particle, in wall order.
#include <omp.h>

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

// True when particle i may touch wall w (within the adhesive range, or in contact at the last
// step: `had_contact`).
template <class Wall>
[[gnu::always_inline]] inline bool may_touch(const Wall& w, const Particles& p, std::size_t i, double range_m,
                                             bool had_contact, double& gap_m, Vec3& normal) {
  // (Written as the negation of the skip test, so that a NaN gap goes on to the contact as before.)
  return !(!wall_gap(w, p.position_m[i], p.radius_m[i], range_m, gap_m, normal) || (gap_m >= range_m && !had_contact));
}

// The contact of particle i with one plane or cylinder, on its history in `walls` (a fresh one
// when it had no contact; a contact that begins or ends is recorded in the thread's events and
// applied after the pass: contact_pool.hpp). Returns true, with the force in `c`, when in contact.
template <class Wall>
[[gnu::always_inline]] inline bool wall_step(const Wall& w, const Vec3& wall_velocity_m_s, const PairLaw& law, Particles& p,
                                             std::size_t i, double range_m, double dt_s, ParticleWallHistories& walls,
                                             Vec3& f, Vec3& t, StepStats& tally, WallContact& c) {
  const std::uint32_t slot = walls.slot[i];
  double gap;
  Vec3 normal;
  bool touching = false;
  ContactHistory fresh;
  if (may_touch(w, p, i, range_m, slot != kNoContact, gap, normal)) {
    ContactHistory& h = slot != kNoContact ? walls.pool[slot] : fresh;
    touching = add_wall_contact(p, i, law, normal, -gap, wall_velocity_m_s, h, dt_s, f, t, tally, c);
  }
  if (touching && slot == kNoContact) walls.events[omp_get_thread_num()].began.emplace_back(static_cast<std::uint32_t>(i), fresh);
  if (!touching && slot != kNoContact) walls.events[omp_get_thread_num()].ended.push_back(static_cast<std::uint32_t>(i));
  return touching;
}

}  // namespace

void System::add_plane_forces(StepStats& tally) {
  if (planes_.empty()) return;  // the same for every thread: all or none meet the loop
  Particles& p = particles_;
  const double dt = settings_.time_step_s;
  for_each_particle_sum(p, [&](std::size_t i, Vec3& f, Vec3& t) {
    for (std::size_t w = 0; w < planes_.size(); ++w) {
      const PlaneWall& pw = planes_[w];
      WallContact c;
      const bool touching = wall_step(pw, pw.velocity_m_s + pw.surface_velocity_m_s, materials_.pair(p.material[i], pw.material),
                                      p, i, range_m_, dt, plane_history_[w], f, t, tally, c);
      if (pw.measure_force) plane_particle_force_[w][i] = touching ? -c.force.force_N : Vec3{};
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
      WallContact c;
      wall_step(cw, cw.velocity_m_s, materials_.pair(p.material[i], cw.material), p, i, range_m_, dt, cylinder_history_[w], f,
                t, tally, c);
    }
  });
}

void System::apply_wall_contact_events() {
  for (auto* walls : {&plane_history_, &cylinder_history_})
    for (auto& h : *walls) h.apply_events();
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
