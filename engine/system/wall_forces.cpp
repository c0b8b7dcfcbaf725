// The plane and cylinder steps of force pass 2 (see System::compute_forces), and the serial sum of
// the measured plane forces. Each wall of a kind in turn, per particle, in wall order.
#include <algorithm>
#include <limits>
#include <omp.h>

#include "engine/contact/contact_lanes.hpp"
#include "engine/system/system.hpp"
#include "engine/system/wall_screen.hpp"
#include "engine/system/wall_contact.hpp"

namespace regocal {

namespace {

// Particles staged per block of the wall pass; each wall's lanes get at most one entry per particle.
constexpr std::size_t kWallBlockParticles = 32;
static_assert(kWallBlockParticles <= ContactLanes::kCapacity);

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

namespace {

// Whether a wall's per-particle forces are kept for its measured total (plane.hpp).
inline bool measures_force(const PlaneWall& w) { return w.measure_force; }
inline bool measures_force(const CylinderWall&) { return false; }

// Stages the contacts of particle i with `walls` that may touch it, or had a contact at the last
// step; writes zero measured forces for the walls it cannot touch (measured: per wall, or null).
template <class Wall, class WallVelocity>
void stage_wall_particle(const std::vector<Wall>& walls, std::uint32_t candidates, WallVelocity&& velocity_of,
                         const MaterialTable& materials, const Particles& p, std::size_t i, double range_m,
                         std::vector<ParticleWallHistories>& histories, std::vector<std::vector<Vec3>>* measured,
                         WallContactBlock& b) {
  const std::size_t first_entry = b.entry.size();
  bool any = false;
  for (std::size_t w = 0; w < walls.size(); ++w) {
    const Wall& wall = walls[w];
    if (w < 32 && !((candidates >> w) & 1u)) {  // cannot touch it (screen_walls_if_needed): nothing to do
      b.entry.push_back(WallContactBlock::kNoEntry);
      continue;
    }
    const std::uint32_t slot = histories[w].slot[i];
    double gap = 0;
    Vec3 normal;
    const bool may = may_touch(wall, p, i, range_m, slot != kNoContact, gap, normal);
    if (!may && slot == kNoContact) {
      if (measures_force(wall)) (*measured)[w][i] = Vec3{};
      b.entry.push_back(WallContactBlock::kNoEntry);
      continue;
    }
    any = true;
    ContactLanes& c = b.lanes[w];  // room: a block has at most kWallBlockParticles particles
    const std::size_t e = c.count++;
    b.entry.push_back(static_cast<std::uint32_t>(e));
    const PairLaw* law = &materials.pair(p.material[i], wall.material);
    if (e == 0) b.law[w] = law;
    const Vec3 v = p.velocity_m_s[i], s = p.angular_velocity_rad_s[i], u = velocity_of(wall);
    c.nx[e] = normal.x, c.ny[e] = normal.y, c.nz[e] = normal.z, c.overlap[e] = -gap;
    c.r_i[e] = p.radius_m[i], c.r_j[e] = p.radius_m[i], c.inv_m_i[e] = p.inv_mass_1_kg[i];
    c.vix[e] = v.x, c.viy[e] = v.y, c.viz[e] = v.z, c.wix[e] = s.x, c.wiy[e] = s.y, c.wiz[e] = s.z;
    c.vjx[e] = u.x, c.vjy[e] = u.y, c.vjz[e] = u.z;
    const bool has_history = slot != kNoContact;
    // Only a contact with a history, which may touch, of the wall's first law can be regular.
    c.stage_history(e, has_history ? histories[w].pool[slot] : ContactHistory{}, has_history && may && law == b.law[w]);
  }
  if (any) b.particle.push_back(i);
  else b.entry.resize(first_entry);
}

// True when the walls of a kind must be screened again: another count, a changed shape, or one
// moved more than `allowed_m` since `then`.
template <class Wall>
bool walls_changed(const std::vector<Wall>& now, const std::vector<Wall>& then, double allowed_m) {
  if (now.size() != then.size()) return true;
  for (std::size_t w = 0; w < now.size(); ++w)
    if (!same_shape(now[w], then[w]) || !(moved_m(now[w], then[w]) <= allowed_m)) return true;
  return false;
}

// Screens every particle against every wall of a kind: bit w of candidates[i] when particle i may
// reach wall w, or is in contact with it. Measured per-particle forces of the particles left out are
// zero (they are not in contact; the wall pass no longer writes them).
template <class Wall>
void screen(const std::vector<Wall>& walls, const Particles& p, const std::vector<ParticleWallHistories>& histories,
            double range_m, double margin_m, std::vector<std::uint32_t>& candidates, std::vector<std::vector<Vec3>>* measured) {
  const std::size_t n = p.size();
  if (walls.size() > 32) {
    candidates.assign(n, ~0u);
    return;
  }
  candidates.assign(n, 0u);
  for (std::size_t w = 0; w < walls.size(); ++w)
    for (std::size_t i = 0; i < n; ++i) {
      if (histories[w].slot[i] != kNoContact || may_reach(walls[w], p.position_m[i], p.radius_m[i], range_m, margin_m))
        candidates[i] |= 1u << w;
      else if (measured != nullptr && measures_force(walls[w]))
        (*measured)[w][i] = Vec3{};
    }
}

}  // namespace

// One wall kind's step of pass 2 (planes or cylinders): the particles of this thread's static
// share in blocks, each wall's staged contacts through the four-lane kernel, then each particle's
// contacts added in wall order (irregular ones through wall_step, the scalar law), as the loop
// over particles and walls did.
template <class Wall, class WallVelocity>
void System::wall_pass(const std::vector<Wall>& walls, const std::vector<std::uint32_t>& candidates, WallVelocity&& velocity_of,
                       std::vector<ParticleWallHistories>& histories, std::vector<std::vector<Vec3>>* measured, StepStats& tally) {
  Particles& p = particles_;
  const double dt = settings_.time_step_s;
  WallContactBlock& b = wall_blocks_[omp_get_thread_num()];
  b.lanes.resize(std::max(b.lanes.size(), walls.size()));
  b.law.assign(walls.size(), nullptr);
  b.computed.assign(walls.size(), 0);
  auto finish = [&] {
    const std::size_t nw = walls.size();
    for (std::size_t w = 0; w < nw; ++w) {
      ContactLanes& c = b.lanes[w];
      b.computed[w] = settings_.four_lane_contacts && c.count > 0 && lanes_support(*b.law[w]);
      if (!b.computed[w]) continue;
      c.pad();
      wall_contact_force_lanes(*b.law[w], dt, c);
    }
    for (std::size_t q = 0; q < b.particle.size(); ++q) {
      const std::size_t i = b.particle[q];
      Vec3 f = p.force_N[i], t = p.torque_N_m[i];
      for (std::size_t w = 0; w < nw; ++w) {
        const std::uint32_t e = b.entry[q * nw + w];
        if (e == WallContactBlock::kNoEntry) continue;
        Vec3* measured_force = measures_force(walls[w]) ? &(*measured)[w][i] : nullptr;
        const ContactLanes& c = b.lanes[w];
        if (!b.computed[w] || !c.regular[e]) {
          WallContact contact;
          const Wall& wall = walls[w];
          const bool touching = wall_step(wall, velocity_of(wall), materials_.pair(p.material[i], wall.material), p, i, range_m_,
                                          dt, histories[w], f, t, tally, contact);
          if (measured_force != nullptr) *measured_force = touching ? -contact.force.force_N : Vec3{};
          continue;
        }
        ++tally.contacts;
        tally.max_overlap_ratio = std::max(tally.max_overlap_ratio, c.overlap_ratio[e]);
        const Vec3 force{c.fx[e], c.fy[e], c.fz[e]};
        f += force;
        t += Vec3{c.tix[e], c.tiy[e], c.tiz[e]};
        c.store_history(e, histories[w].pool[histories[w].slot[i]]);
        if (measured_force != nullptr) *measured_force = -force;
      }
      p.force_N[i] = f;
      p.torque_N_m[i] = t;
    }
    for (std::size_t w = 0; w < nw; ++w) b.lanes[w].count = 0;
    b.particle.clear();
    b.entry.clear();
    b.law.assign(nw, nullptr);
  };
  const std::size_t n = p.size();
  // The same static schedule over the same count as every step of pass 2 (compute_forces): each
  // thread stages, and later sums, only its own particles.
#pragma omp for schedule(static) nowait
  for (std::size_t i = 0; i < n; ++i) {
    if (candidates[i] == 0) continue;  // near no wall of this kind (walls.size() > 32: all bits set)
    stage_wall_particle(walls, candidates[i], velocity_of, materials_, p, i, range_m_, histories, measured, b);
    if (b.particle.size() >= kWallBlockParticles) finish();
  }
  finish();
}

// Between two screens a particle moves at most a skin (half a skin before the screen since its last
// re-listing, half after: System::step re-lists beyond that) and a wall half a skin (screened again
// beyond that): the screen's margin is twice the skin, which leaves room for rounding.
void System::screen_walls_if_needed() {
  const double allowed_m = 0.5 * settings_.skin_m, margin_m = 2.0 * settings_.skin_m;
  const bool planes_changed = !walls_screened_ || walls_changed(planes_, planes_at_screen_, allowed_m);
  const bool cylinders_changed = !walls_screened_ || walls_changed(cylinders_, cylinders_at_screen_, allowed_m);
  if (planes_changed) {
    screen(planes_, particles_, plane_history_, range_m_, margin_m, plane_candidates_, &plane_particle_force_);
    planes_at_screen_ = planes_;
  }
  if (cylinders_changed) {
    screen(cylinders_, particles_, cylinder_history_, range_m_, margin_m, cylinder_candidates_, nullptr);
    cylinders_at_screen_ = cylinders_;
  }
  walls_screened_ = true;
}

void System::add_plane_forces(StepStats& tally) {
  if (planes_.empty()) return;  // the same for every thread: all or none meet the loop
  wall_pass(planes_, plane_candidates_, [](const PlaneWall& w) { return w.velocity_m_s + w.surface_velocity_m_s; },
            plane_history_, &plane_particle_force_, tally);
}

void System::add_cylinder_forces(StepStats& tally) {
  if (cylinders_.empty()) return;
  wall_pass(cylinders_, cylinder_candidates_, [](const CylinderWall& w) { return w.velocity_m_s; }, cylinder_history_, nullptr,
            tally);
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
