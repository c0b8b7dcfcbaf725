#include "engine/system/system.hpp"

#include <algorithm>
#include <cmath>
#include <omp.h>
#include <sstream>

#include "engine/core/errors.hpp"

namespace regocal {

namespace {

template <class T>
void apply_order(std::vector<T>& v, const std::vector<std::uint32_t>& order, std::size_t stride = 1) {
  std::vector<T> out(order.size() * stride);
  for (std::size_t k = 0; k < order.size(); ++k)
    for (std::size_t s = 0; s < stride; ++s) out[k * stride + s] = v[order[k] * stride + s];
  v.swap(out);
}

// The particle-wall contact geometry for a wall point moving at `wall_velocity` (no wall rotation).
ContactGeometry wall_geometry(const Particles& p, std::size_t i, const Vec3& normal, double overlap,
                              const Vec3& wall_velocity, double& arm_m) {
  ContactGeometry g;
  g.normal = normal;
  g.overlap_m = overlap;
  arm_m = p.radius_m[i] - std::max(overlap, 0.0);
  g.relative_velocity_m_s = p.velocity_m_s[i] - arm_m * cross(p.angular_velocity_rad_s[i], normal) - wall_velocity;
  g.relative_spin_rad_s = p.angular_velocity_rad_s[i];
  g.radius_eff_m = p.radius_m[i];
  g.mass_eff_kg = 1.0 / p.inv_mass_1_kg[i];
  g.rolling_inertia_kg_m2 = solid_sphere_rolling_inertia_kg_m2(g.mass_eff_kg, p.radius_m[i]);
  return g;
}

}  // namespace

System::System(MaterialTable materials, SystemSettings settings)
    : materials_(std::move(materials)), settings_(settings) {
  if (!(settings_.time_step_s > 0)) throw ConfigError("time.step_s", "time step must be positive");
}

int System::add_plane(const PlaneWall& w) {
  planes_.push_back(w);
  plane_history_.emplace_back(particles_.size());
  plane_particle_force_.emplace_back();
  plane_force_.emplace_back();
  needs_rebuild_ = true;
  return static_cast<int>(planes_.size()) - 1;
}

int System::add_cylinder(const CylinderWall& w) {
  cylinders_.push_back(w);
  cylinder_history_.emplace_back(particles_.size());
  needs_rebuild_ = true;
  return static_cast<int>(cylinders_.size()) - 1;
}

int System::add_mesh(MeshWall w) {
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
  // Histories are per particle before the re-order; grow them for particles added since.
  for (auto& h : plane_history_) h.resize(p.size());
  for (auto& h : cylinder_history_) h.resize(p.size());
  for (auto& l : mesh_lists_) l.slots.resize(p.size() * kMeshSlots);

  const std::vector<std::uint32_t> order = neighbors_.rebuild(p, remove, extra, settings_.threads);
  for (auto& h : plane_history_) apply_order(h, order);
  for (auto& h : cylinder_history_) apply_order(h, order);
  for (auto& l : mesh_lists_) apply_order(l.slots, order, kMeshSlots);
  const std::size_t n = p.size();
  position_at_build_ = p.position_m;
  pair_reaction_.assign(neighbors_.pairs().size(), Reaction{});
  pair_active_.resize(neighbors_.pairs().size());
  for (std::size_t k = 0; k < pair_active_.size(); ++k) pair_active_[k] = neighbors_.pairs().history[k].touching;
  for (auto& f : plane_particle_force_) f.assign(n, Vec3{});

  for (std::size_t m = 0; m < meshes_.size(); ++m) {
    MeshWall& w = *meshes_[m];
    MeshSearchGrid& grid = mesh_grids_[m];
    grid.sync(w.mesh);
    MeshLists& l = mesh_lists_[m];
    std::vector<std::vector<int>> cand(n);
#pragma omp parallel for schedule(static) num_threads(settings_.threads)
    for (std::size_t i = 0; i < n; ++i) grid.candidates(w.mesh, p.position_m[i], p.radius_m[i] + extra, cand[i]);
    l.start.assign(n + 1, 0);
    for (std::size_t i = 0; i < n; ++i) l.start[i + 1] = l.start[i] + static_cast<std::uint32_t>(cand[i].size());
    l.triangles.resize(l.start[n]);
    for (std::size_t i = 0; i < n; ++i) std::copy(cand[i].begin(), cand[i].end(), l.triangles.begin() + l.start[i]);
    l.per_particle.assign(n, {});
    l.offset_at_build = w.mesh.offset_m;
  }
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
  Particles& p = particles_;
  const std::size_t n = p.size();
  const double dt = settings_.time_step_s;
  const PairList& pl = neighbors_.pairs();
  std::vector<ContactHistory>& hist = neighbors_.pairs().history;
  std::size_t contacts = 0;
  double max_ratio = 0;
  const int nt = settings_.threads;

  // Pass 1: every listed pair once; action on i, reaction stored for j.
#pragma omp parallel for schedule(static) num_threads(nt) reduction(+ : contacts) reduction(max : max_ratio)
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 f_i{}, t_i{};
    const Vec3 x_i = p.position_m[i], v_i = p.velocity_m_s[i], w_i = p.angular_velocity_rad_s[i];
    const double r_i = p.radius_m[i], m_i = 1.0 / p.inv_mass_1_kg[i];
    for (std::uint32_t k = pl.row_start[i]; k < pl.row_start[i + 1]; ++k) {
      const std::uint32_t j = pl.partner[k];
      const Vec3 d = x_i - p.position_m[j];
      const double r_j = p.radius_m[j];
      const double dist2 = norm2(d);
      const double touch = r_i + r_j + range_m_;
      // pair_active_ holds last step's contact state (a byte per pair), so idle neighbour pairs never
      // touch their 64-byte history.
      if (dist2 >= touch * touch && !pair_active_[k]) continue;
      const double dist = std::sqrt(dist2);
      ContactGeometry g;
      g.normal = d * (1.0 / dist);
      g.overlap_m = r_i + r_j - dist;
      const double a_i = r_i - 0.5 * std::max(g.overlap_m, 0.0), a_j = r_j - 0.5 * std::max(g.overlap_m, 0.0);
      const Vec3 w_j = p.angular_velocity_rad_s[j];
      g.relative_velocity_m_s = (v_i - a_i * cross(w_i, g.normal)) - (p.velocity_m_s[j] + a_j * cross(w_j, g.normal));
      g.relative_spin_rad_s = w_i - w_j;
      g.radius_eff_m = r_i * r_j / (r_i + r_j);
      const double m_j = 1.0 / p.inv_mass_1_kg[j];
      g.mass_eff_kg = m_i * m_j / (m_i + m_j);
      const double ri_i = solid_sphere_rolling_inertia_kg_m2(m_i, r_i), ri_j = solid_sphere_rolling_inertia_kg_m2(m_j, r_j);
      g.rolling_inertia_kg_m2 = ri_i * ri_j / (ri_i + ri_j);
      ContactForce cf;
      if (!contact_force(materials_.pair(p.material[i], p.material[j]), g, hist[k], dt, cf)) {
        pair_active_[k] = 0;
        continue;
      }
      ++contacts;
      max_ratio = std::max(max_ratio, g.overlap_m / std::min(r_i, r_j));
      const Vec3 n_x_ft = cross(g.normal, cf.tangential_force_N);
      f_i += cf.force_N;
      t_i += cf.rolling_torque_Nm - a_i * n_x_ft;
      pair_active_[k] = 1;
      pair_reaction_[k] = {-cf.force_N, -cf.rolling_torque_Nm - a_j * n_x_ft};
    }
    p.force_N[i] = f_i;
    p.torque_N_m[i] = t_i;
  }

  // Pass 2: reactions, walls, gravity, per particle in a fixed order.
  const Vec3 g_acc = settings_.gravity_m_s2;
#pragma omp parallel num_threads(nt) reduction(+ : contacts) reduction(max : max_ratio)
  {
    std::vector<MeshContact> mesh_contacts;
    std::vector<int> cand;
#pragma omp for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      Vec3 f = p.force_N[i], t = p.torque_N_m[i];
      for (std::uint32_t q = pl.incoming_start[i]; q < pl.incoming_start[i + 1]; ++q) {
        const std::uint32_t k = pl.incoming_pair[q];
        if (!pair_active_[k]) continue;
        f += pair_reaction_[k].force_N;
        t += pair_reaction_[k].torque_N_m;
      }
      const double r_i = p.radius_m[i];
      auto apply_wall = [&](const PairLaw& law, const Vec3& normal, double overlap, const Vec3& wall_v,
                            ContactHistory& h, Vec3* store, ContactForce* out_cf, Vec3* out_vt) {
        double arm;
        ContactGeometry geo = wall_geometry(p, i, normal, overlap, wall_v, arm);
        ContactForce cf;
        if (!contact_force(law, geo, h, dt, cf)) {
          if (store) *store = Vec3{};
          return false;
        }
        ++contacts;
        max_ratio = std::max(max_ratio, overlap / r_i);
        f += cf.force_N;
        t += cf.rolling_torque_Nm - arm * cross(normal, cf.tangential_force_N);
        if (store) *store = -cf.force_N;
        if (out_cf) *out_cf = cf;
        if (out_vt) {
          const Vec3& vr = geo.relative_velocity_m_s;
          *out_vt = vr - dot(vr, normal) * normal;
        }
        return true;
      };
      for (std::size_t w = 0; w < planes_.size(); ++w) {
        const PlaneWall& pw = planes_[w];
        double gap;
        ContactHistory& h = plane_history_[w][i];
        Vec3* store = pw.measure_force ? &plane_particle_force_[w][i] : nullptr;
        if (!plane_gap(pw, p.position_m[i], r_i, gap) || (gap >= range_m_ && !h.touching)) {
          if (h.touching) h = ContactHistory{};  // write only when there is something to clear
          if (store) *store = Vec3{};
          continue;
        }
        apply_wall(materials_.pair(p.material[i], pw.material), pw.normal, -gap, pw.velocity_m_s + pw.surface_velocity_m_s,
                   h, store, nullptr, nullptr);
      }
      for (std::size_t w = 0; w < cylinders_.size(); ++w) {
        const CylinderWall& cw = cylinders_[w];
        double gap;
        Vec3 normal;
        ContactHistory& h = cylinder_history_[w][i];
        if (!cylinder_gap(cw, p.position_m[i], r_i, gap, normal, range_m_) || (gap >= range_m_ && !h.touching)) {
          if (h.touching) h = ContactHistory{};
          continue;
        }
        apply_wall(materials_.pair(p.material[i], cw.material), normal, -gap, cw.velocity_m_s, h, nullptr, nullptr, nullptr);
      }
      for (std::size_t m = 0; m < meshes_.size(); ++m) {
        MeshWall& mw = *meshes_[m];
        MeshLists& l = mesh_lists_[m];
        auto& records = l.per_particle[i];
        records.clear();
        MeshSlot* slots = &l.slots[i * kMeshSlots];
        if (l.start[i] == l.start[i + 1]) {
          for (int s = 0; s < kMeshSlots; ++s) slots[s] = MeshSlot{};
          continue;
        }
        cand.assign(l.triangles.begin() + l.start[i], l.triangles.begin() + l.start[i + 1]);
        sphere_mesh_contacts(mw.mesh, cand, p.position_m[i], r_i, range_m_, mesh_contacts, mw.one_sided);
        bool kept[kMeshSlots] = {false, false, false, false, false, false};
        const PairLaw& law = materials_.pair(p.material[i], mw.material);
        for (const MeshContact& c : mesh_contacts) {
          int slot = -1;
          for (int s = 0; s < kMeshSlots; ++s)
            if (slots[s].feature == c.feature_id) slot = s;
          for (int s = 0; s < kMeshSlots && slot < 0; ++s)
            if (slots[s].feature < 0 && !kept[s]) slot = s, slots[s] = MeshSlot{c.feature_id, {}};
          ContactHistory scratch;
          ContactHistory& h = slot >= 0 ? slots[slot].history : scratch;
          if (slot >= 0) kept[slot] = true;
          ContactForce cf;
          Vec3 v_t;
          if (!apply_wall(law, c.normal, r_i - c.distance_m, mw.mesh.velocity_m_s, h, nullptr, &cf, &v_t)) continue;
          const double speed_t = norm(v_t);
          records.push_back({c.triangle, -cf.force_N, std::abs(dot(cf.tangential_force_N, v_t)) * dt,
                             std::abs(cf.normal_force_N) * dt, norm(cf.force_N) * speed_t * dt});
        }
        for (int s = 0; s < kMeshSlots; ++s)
          if (!kept[s]) slots[s] = MeshSlot{};
      }
      p.force_N[i] = f + g_acc * (1.0 / p.inv_mass_1_kg[i]);
      p.torque_N_m[i] = t;
    }
  }
  stats_.contacts = contacts;
  stats_.max_overlap_ratio = max_ratio;

  // Serial, ordered reductions onto walls (deterministic).
  for (std::size_t w = 0; w < planes_.size(); ++w) {
    if (!planes_[w].measure_force) continue;
    Vec3 s{};
    for (const Vec3& f : plane_particle_force_[w]) s += f;
    plane_force_[w] = s;
  }
  for (std::size_t m = 0; m < meshes_.size(); ++m) {
    MeshWall& mw = *meshes_[m];
    Vec3 s{};
    double count = 0;
    for (const auto& records : mesh_lists_[m].per_particle)
      for (const auto& r : records) {
        s += r.force_on_mesh_N;
        count += 1;
        if (mw.wear_enabled) mw.wear.accumulate(r.triangle, r.shear_work_J, r.normal_impulse_N_s, r.force_sliding_J);
      }
    mw.contact_force_N = s;
    mw.contact_count = count;
  }
  if (max_ratio > settings_.max_overlap_fraction) {
    // Find the particle with the largest overlap to name it.
    for (std::size_t i = 0; i < n; ++i)
      for (std::uint32_t k = pl.row_start[i]; k < pl.row_start[i + 1]; ++k) {
        const std::uint32_t j = pl.partner[k];
        const double ov = p.radius_m[i] + p.radius_m[j] - norm(p.position_m[i] - p.position_m[j]);
        if (ov / std::min(p.radius_m[i], p.radius_m[j]) > settings_.max_overlap_fraction) {
          std::ostringstream s;
          s << "overlap with particle id " << p.id[j] << " is " << ov / std::min(p.radius_m[i], p.radius_m[j])
            << " of the smaller radius (limit max_overlap_fraction = " << settings_.max_overlap_fraction
            << "): the time step is too large or the particles too soft for the impact speed";
          blow_up(i, s.str());
        }
      }
    std::ostringstream s;
    s << "a wall overlap reached " << max_ratio << " of the particle radius (limit max_overlap_fraction = "
      << settings_.max_overlap_fraction << ")";
    throw BlowUpError("step " + std::to_string(steps_) + ": " + s.str());
  }
}

void System::blow_up(std::size_t i, const std::string& what) const {
  const Vec3& x = particles_.position_m[i];
  const Vec3& v = particles_.velocity_m_s[i];
  std::ostringstream s;
  s << "step " << steps_ << " (t = " << time_s_ << " s): particle id " << particles_.id[i] << " at (" << x.x << ", " << x.y
    << ", " << x.z << ") m with velocity (" << v.x << ", " << v.y << ", " << v.z << ") m/s: " << what;
  throw BlowUpError(s.str());
}

void System::check_state() const {
  // Called when the fused screen in step() found a bad particle: name the first one.
  const Particles& p = particles_;
  const double vmax2 = settings_.max_speed_m_s * settings_.max_speed_m_s;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!is_finite(p.position_m[i]) || !is_finite(p.velocity_m_s[i]) || !is_finite(p.angular_velocity_rad_s[i]))
      blow_up(i, "state is not finite (NaN or inf): numerical blow-up");
    if (!(norm2(p.velocity_m_s[i]) <= vmax2)) {
      std::ostringstream s;
      s << "speed " << norm(p.velocity_m_s[i]) << " m/s exceeds max_speed_m_s = " << settings_.max_speed_m_s
        << " (a particle escaping at huge speed: the time step is too large or a wall moves too fast)";
      blow_up(i, s.str());
    }
  }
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
      e.elastic_J += hertz_elastic_energy_J(law.effective_youngs_Pa, R, ov) + 0.5 * spring_N_m * norm2(pl.history[k].tangential_spring_m);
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
  bytes += pl.partner.size() * (sizeof(std::uint32_t) * 2 + sizeof(ContactHistory) + sizeof(Reaction) + 1);
  bytes += (pl.row_start.size() + pl.incoming_start.size()) * sizeof(std::uint32_t);
  bytes += position_at_build_.size() * sizeof(Vec3);
  for (const auto& h : plane_history_) bytes += h.size() * sizeof(ContactHistory);
  for (const auto& h : cylinder_history_) bytes += h.size() * sizeof(ContactHistory);
  return bytes / n;
}

}  // namespace regocal
