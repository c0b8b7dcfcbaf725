#include "engine/system/system.hpp"

#include <algorithm>
#include <cmath>
#include <omp.h>

#include "engine/core/errors.hpp"

namespace regocal {

namespace {
bool invalid(std::string* why, const std::string& reason) {
  if (why) *why = reason;
  return false;
}
}  // namespace

bool SystemSettings::is_valid(std::string* why) const {
  if (!is_finite(gravity_m_s2)) return invalid(why, "gravity_m_s2 must be finite");
  if (!(time_step_s > 0) || !std::isfinite(time_step_s)) return invalid(why, "time step must be positive and finite");
  if (!(skin_m >= 0) || !std::isfinite(skin_m)) return invalid(why, "skin_m must be >= 0 and finite (0: half the largest radius)");
  if (!(max_overlap_fraction > 0 && max_overlap_fraction <= 1)) return invalid(why, "max_overlap_fraction must be in (0, 1]");
  if (!(max_speed_m_s > 0)) return invalid(why, "max_speed_m_s must be positive");
  if (threads < 1) return invalid(why, "threads must be at least 1");
  return true;
}

bool MeshWall::is_valid(std::string* why) const {
  if (!load_controlled) return true;
  if (!(mass_kg > 0) || !std::isfinite(mass_kg)) return invalid(why, "a load-controlled mesh needs a positive, finite mass_kg");
  if (!(dashpot_N_s_m >= 0) || !std::isfinite(dashpot_N_s_m)) {
    return invalid(why, "a load-controlled mesh needs a dashpot_N_s_m >= 0 and finite");
  }
  return true;
}

System::System(MaterialTable materials, SystemSettings settings)
    : materials_(std::move(materials)), settings_(settings) {
  if (std::string why; !settings_.is_valid(&why)) throw ConfigError("", "system settings: " + why);
}

int System::add_plane(const PlaneWall& w) {
  planes_.push_back(w);
  plane_history_.emplace_back().slot.assign(particles_.size(), kNoContact);
  plane_particle_force_.emplace_back();
  plane_force_.emplace_back();
  needs_rebuild_ = true;
  return static_cast<int>(planes_.size()) - 1;
}

int System::add_cylinder(const CylinderWall& w) {
  cylinders_.push_back(w);
  cylinder_history_.emplace_back().slot.assign(particles_.size(), kNoContact);
  needs_rebuild_ = true;
  return static_cast<int>(cylinders_.size()) - 1;
}

int System::add_mesh(MeshWall w) {
  if (std::string why; !w.is_valid(&why)) throw ConfigError("", "mesh wall '" + w.mesh.name + "': " + why);
  if (w.mesh.edges.empty()) w.mesh.build_topology();
  if (w.wear_enabled && w.wear.shear_work_J.size() != w.mesh.triangles.size()) w.wear = WearState(w.mesh);
  meshes_.push_back(std::make_unique<MeshWall>(std::move(w)));
  mesh_grids_.emplace_back(meshes_.back()->mesh);
  mesh_lists_.emplace_back();
  needs_rebuild_ = true;
  return static_cast<int>(meshes_.size()) - 1;
}

void System::validate_pairs() const {
  std::vector<char> used(materials_.size(), 0);
  for (auto m : particles_.material) used[m] = 1;
  for (int a = 0; a < materials_.size(); ++a) {
    if (!used[a]) continue;
    for (int b = 0; b < materials_.size(); ++b)
      if (used[b]) materials_.require_pair(a, b);
    for (const auto& w : planes_) materials_.require_pair(a, w.material);
    for (const auto& w : cylinders_) materials_.require_pair(a, w.material);
    for (const auto& w : meshes_) materials_.require_pair(a, w->material);
  }
}

void System::rebuild_lists(const std::vector<char>* remove) {
  Particles& p = particles_;
  double r_max = 0;
  for (double r : p.radius_m) r_max = std::max(r_max, r);
  range_m_ = 0;
  for (int a = 0; a < materials_.size(); ++a)
    for (int b = 0; b < materials_.size(); ++b)
      if (materials_.has_pair(a, b)) range_m_ = std::max(range_m_, contact_range_m(materials_.pair(a, b), r_max));
  if (settings_.skin_m <= 0) settings_.skin_m = 0.5 * r_max;
  const double extra = settings_.skin_m + range_m_;

  const std::vector<std::uint32_t> order = neighbors_.rebuild(p, remove, extra, settings_.threads);
  // Each thread of a force pass records the contacts it begins and ends (contact_pool.hpp).
  for (auto* walls : {&plane_history_, &cylinder_history_})
    for (auto& h : *walls) {
      h.reorder(order);
      h.events.resize(settings_.threads);
    }
  pair_events_.resize(settings_.threads);
  pair_began_reaction_.resize(settings_.threads);
  pair_blocks_.resize(settings_.threads);
  wall_blocks_.resize(settings_.threads);
  for (auto& l : mesh_lists_) l.slot_block = reordered_slots(l.slot_block, order);  // packed by the candidates below
  const std::size_t n = p.size();
  position_at_build_ = p.position_m;
  pair_reaction_.clear();
  size_pair_reactions();
  for (auto& f : plane_particle_force_) f.assign(n, Vec3{});

  rebuild_mesh_candidates(extra);
  walls_screened_ = false;  // particles re-ordered: screen_walls_if_needed before the next forces
  needs_rebuild_ = false;
}

std::size_t System::remove_particles_if(const std::function<bool(std::size_t)>& remove) {
  std::vector<char> mark(particles_.size(), 0);
  std::size_t count = 0;
  for (std::size_t i = 0; i < particles_.size(); ++i)
    if (remove(i)) mark[i] = 1, ++count;
  if (count > 0) {
    rebuild_lists(&mark);
    forces_valid_ = false;
  }
  return count;
}

void System::compute_forces() {
  screen_walls_if_needed();
  StepStats tally;
  add_pair_forces(tally);
  std::size_t contacts = tally.contacts;
  double max_ratio = tally.max_overlap_ratio;
#pragma omp parallel num_threads(settings_.threads) reduction(+ : contacts) reduction(max : max_ratio)
  {
    StepStats mine;
    gather_pair_reactions();
    add_plane_forces(mine);
    add_cylinder_forces(mine);
    add_mesh_forces(mine);
    add_gravity();
    contacts += mine.contacts;
    max_ratio = std::max(max_ratio, mine.max_overlap_ratio);
  }
  stats_.contacts = contacts;
  stats_.max_overlap_ratio = max_ratio;
  apply_wall_contact_events();
  sum_plane_forces();
  sum_mesh_contacts();
  check_overlaps(max_ratio);
}

// Gravity last, so that every particle's force is summed in the same order as before the passes
// were split (bitwise reproducible results).
void System::add_gravity() {
  Particles& p = particles_;
  const Vec3 g_acc = settings_.gravity_m_s2;
  const std::size_t n = p.size();
#pragma omp for schedule(static) nowait
  for (std::size_t i = 0; i < n; ++i) p.force_N[i] = p.force_N[i] + g_acc * (1.0 / p.inv_mass_1_kg[i]);
}

void System::step() {
  Particles& p = particles_;
  const double dt = settings_.time_step_s;
  if (needs_rebuild_ || position_at_build_.size() != p.size()) {
    rebuild_lists(nullptr);
    forces_valid_ = false;
  }
  if (!forces_valid_) {
    compute_forces();
    forces_valid_ = true;
  }
  const std::size_t n = p.size();
  double max_disp2 = 0;
#pragma omp parallel for schedule(static) num_threads(settings_.threads) reduction(max : max_disp2)
  for (std::size_t i = 0; i < n; ++i) {
    p.velocity_m_s[i] += (0.5 * dt * p.inv_mass_1_kg[i]) * p.force_N[i];
    p.angular_velocity_rad_s[i] += (0.5 * dt * p.inv_inertia_1_kg_m2[i]) * p.torque_N_m[i];
    p.position_m[i] += dt * p.velocity_m_s[i];
    max_disp2 = std::max(max_disp2, norm2(p.position_m[i] - position_at_build_[i]));
  }
  for (auto& w : planes_) w.point_m += dt * w.velocity_m_s;
  for (auto& w : cylinders_) w.base_center_m += dt * w.velocity_m_s;
  double max_mesh_disp = 0;
  for (std::size_t m = 0; m < meshes_.size(); ++m) {
    MeshWall& mw = *meshes_[m];
    if (mw.load_controlled) {
      // Semi-implicit in the dashpot (unconditionally stable for any c dt / m).
      const double g_z = mw.gravity_on_mesh ? settings_.gravity_m_s2.z * mw.mass_kg : 0.0;
      const double f_z = mw.contact_force_N.z + mw.applied_force_z_N + g_z;
      const double v_z = (mw.mesh.velocity_m_s.z + dt * f_z / mw.mass_kg) / (1.0 + dt * mw.dashpot_N_s_m / mw.mass_kg);
      mw.mesh.velocity_m_s.z = v_z;
      mw.displacement_z_m += v_z * dt;
    }
    if (norm2(mw.mesh.velocity_m_s) > 0) mw.mesh.translate(dt * mw.mesh.velocity_m_s);
    max_mesh_disp = std::max(max_mesh_disp, norm(mw.mesh.offset_m - mesh_lists_[m].offset_at_build));
  }
  if (std::sqrt(max_disp2) + max_mesh_disp > 0.5 * settings_.skin_m) rebuild_lists(nullptr);
  compute_forces();
  // Second half kick, fused with the speed / finiteness screen (NaN fails every comparison).
  const double vmax2 = settings_.max_speed_m_s * settings_.max_speed_m_s;
  int bad = 0;
#pragma omp parallel for schedule(static) num_threads(settings_.threads) reduction(+ : bad)
  for (std::size_t i = 0; i < n; ++i) {
    p.velocity_m_s[i] += (0.5 * dt * p.inv_mass_1_kg[i]) * p.force_N[i];
    p.angular_velocity_rad_s[i] += (0.5 * dt * p.inv_inertia_1_kg_m2[i]) * p.torque_N_m[i];
    const double v2 = norm2(p.velocity_m_s[i]);
    const double w2 = norm2(p.angular_velocity_rad_s[i]);
    const double x2 = norm2(p.position_m[i]);
    if (!(v2 <= vmax2) || !(w2 < 1e300) || !(x2 < 1e300)) ++bad;
  }
  time_s_ += dt;
  ++steps_;
  if (bad) check_state();
}

void System::run(long steps, const std::function<void(long)>& each) {
  for (long s = 0; s < steps; ++s) {
    step();
    if (each) each(steps_);
  }
}

EnergyBreakdown System::energy() const {
  EnergyBreakdown e;
  const Particles& p = particles_;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double m = 1.0 / p.inv_mass_1_kg[i];
    e.kinetic_J += 0.5 * m * norm2(p.velocity_m_s[i]);
    e.rotational_J += 0.5 * norm2(p.angular_velocity_rad_s[i]) / p.inv_inertia_1_kg_m2[i];
    e.gravitational_J -= m * dot(settings_.gravity_m_s2, p.position_m[i]);
  }
  const PairList& pl = neighbors_.pairs();
  for (std::size_t i = 0; i < p.size() && i + 1 < pl.row_start.size(); ++i)
    for (std::uint32_t k = pl.row_start[i]; k < pl.row_start[i + 1]; ++k) {
      const std::uint32_t j = pl.partner[k];
      const double ov = p.radius_m[i] + p.radius_m[j] - norm(p.position_m[i] - p.position_m[j]);
      if (ov <= 0) continue;
      const PairLaw& law = materials_.pair(p.material[i], p.material[j]);
      const double R = p.radius_m[i] * p.radius_m[j] / (p.radius_m[i] + p.radius_m[j]);
      const double spring_N_m = mindlin_tangential_stiffness_N_m(law.effective_shear_Pa, hertz_contact_radius_m(R, ov));
      const double spring2 = pl.contact[k] == kNoContact ? 0.0 : norm2(pl.history[pl.contact[k]].tangential_spring_m);
      e.elastic_J += hertz_elastic_energy_J(law.effective_youngs_Pa, R, ov) + 0.5 * spring_N_m * spring2;
    }
  for (std::size_t w = 0; w < planes_.size(); ++w)
    for (std::size_t i = 0; i < p.size(); ++i) {
      double gap;
      if (!plane_gap(planes_[w], p.position_m[i], p.radius_m[i], gap) || gap >= 0) continue;
      e.elastic_J += hertz_elastic_energy_J(materials_.pair(p.material[i], planes_[w].material).effective_youngs_Pa,
                                            p.radius_m[i], -gap);
    }
  return e;
}

double System::bytes_per_particle() const {
  const std::size_t n = std::max<std::size_t>(particles_.size(), 1);
  double bytes = 0;
  bytes += particles_.size() * (5 * sizeof(Vec3) + 3 * sizeof(double) + sizeof(std::uint16_t) + sizeof(std::uint32_t));
  const PairList& pl = neighbors_.pairs();
  bytes += pl.partner.size() * sizeof(std::uint32_t) * 3;  // partner, incoming_pair, contact
  bytes += pl.history.capacity() * sizeof(ContactHistory) + pair_reaction_.size() * sizeof(Reaction);
  bytes += (pl.row_start.size() + pl.incoming_start.size()) * sizeof(std::uint32_t);
  bytes += position_at_build_.size() * sizeof(Vec3);
  bytes += (plane_candidates_.size() + cylinder_candidates_.size()) * sizeof(std::uint32_t);
  for (const auto* walls : {&plane_history_, &cylinder_history_})
    for (const auto& h : *walls) bytes += h.slot.size() * sizeof(std::uint32_t) + h.pool.capacity() * sizeof(ContactHistory);
  for (const MeshLists& l : mesh_lists_) {
    bytes += (l.start.size() + l.triangles.size()) * sizeof(std::uint32_t) + l.slots.size() * sizeof(MeshSlot);
    for (const auto& r : l.per_particle) bytes += sizeof(r) + r.capacity() * sizeof(MeshParticleContact);
  }
  return bytes / n;
}

}  // namespace regocal
