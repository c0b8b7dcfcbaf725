// The mesh-wall part of the force loop: the candidate triangles of each particle (rebuilt with the
// neighbour list), the step of force pass 2 that turns the sphere-mesh contacts into forces with
// their feature-keyed history slots (mesh_contact_slots.hpp), and the serial reduction of those
// contacts onto the mesh: its contact force and count and, with wear on, the Archard work per
// triangle (engine/wear/archard.hpp).
#include <algorithm>
#include <cmath>
#include <span>

#include "engine/system/mesh_contact_slots.hpp"
#include "engine/system/system.hpp"
#include "engine/system/wall_contact.hpp"

namespace regocal {

void System::rebuild_mesh_candidates(double reach_extra_m) {
  const Particles& p = particles_;
  const std::size_t n = p.size();
  for (std::size_t m = 0; m < meshes_.size(); ++m) {
    MeshWall& w = *meshes_[m];
    MeshSearchGrid& grid = mesh_grids_[m];
    grid.sync(w.mesh);
    MeshLists& l = mesh_lists_[m];
    std::vector<std::vector<int>> cand(n);
#pragma omp parallel for schedule(static) num_threads(settings_.threads)
    for (std::size_t i = 0; i < n; ++i) grid.candidates(w.mesh, p.position_m[i], p.radius_m[i] + reach_extra_m, cand[i]);
    l.start.assign(n + 1, 0);
    for (std::size_t i = 0; i < n; ++i) l.start[i + 1] = l.start[i] + static_cast<std::uint32_t>(cand[i].size());
    l.triangles.resize(l.start[n]);
    for (std::size_t i = 0; i < n; ++i) std::copy(cand[i].begin(), cand[i].end(), l.triangles.begin() + l.start[i]);
    l.per_particle.assign(n, {});
    l.offset_at_build = w.mesh.offset_m;
    // Slots for the particles with candidates, packed in particle order, carried over where held.
    std::vector<MeshSlot> packed;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t old = l.slot_block[i];
      l.slot_block[i] = kNoContact;
      if (l.start[i] == l.start[i + 1]) continue;
      l.slot_block[i] = static_cast<std::uint32_t>(packed.size());
      if (old != kNoContact)
        packed.insert(packed.end(), l.slots.begin() + old, l.slots.begin() + old + kMeshSlots);
      else
        packed.resize(packed.size() + kMeshSlots);
    }
    l.slots.swap(packed);
  }
}

void System::add_mesh_forces(StepStats& tally) {
  if (meshes_.empty()) return;
  Particles& p = particles_;
  const double dt = settings_.time_step_s;
  std::vector<MeshContact> mesh_contacts;  // per thread, reused across its particles
  for_each_particle_sum(p, [&](std::size_t i, Vec3& f, Vec3& t) {
    const double r_i = p.radius_m[i];
    for (std::size_t m = 0; m < meshes_.size(); ++m) {
      MeshWall& mw = *meshes_[m];
      MeshLists& l = mesh_lists_[m];
      auto& records = l.per_particle[i];
      records.clear();
      if (l.start[i] == l.start[i + 1]) continue;  // no candidates, no slots (rebuild_mesh_candidates)
      MeshSlot* slots = &l.slots[l.slot_block[i]];
      const std::span<const int> cand(l.triangles.data() + l.start[i], l.start[i + 1] - l.start[i]);
      sphere_mesh_contacts(mw.mesh, cand, p.position_m[i], r_i, range_m_, mesh_contacts, mw.one_sided);
      bool kept[kMeshSlots] = {false, false, false, false, false, false};
      const PairLaw& law = materials_.pair(p.material[i], mw.material);
      for (const MeshContact& c : mesh_contacts) {
        const int slot = claim_mesh_slot(slots, kept, c.feature_id);
        ContactHistory scratch;
        ContactHistory& h = slot >= 0 ? slots[slot].history : scratch;
        WallContact wc;
        if (!add_wall_contact(p, i, law, c.normal, r_i - c.distance_m, mw.mesh.velocity_m_s, h, dt, f, t, tally, wc)) continue;
        const ContactForce& cf = wc.force;
        const Vec3& vr = wc.relative_velocity_m_s;
        const Vec3 v_t = vr - dot(vr, c.normal) * c.normal;
        const double speed_t = norm(v_t);
        // Rolling work: what the contact's rolling resistance dissipated (rolling_epsd.hpp), not
        // |M_r . w| dt, which also counts the elastic rolling spring's loading and unloading.
        records.push_back({c.triangle, -cf.force_N, std::abs(dot(cf.tangential_force_N, v_t)) * dt,
                           std::abs(cf.normal_force_N) * dt, norm(cf.force_N) * speed_t * dt, cf.rolling_dissipated_J});
      }
      free_unkept_slots(slots, kept);
    }
  });
}

void System::sum_mesh_contacts() {
  for (std::size_t m = 0; m < meshes_.size(); ++m) {
    MeshWall& mw = *meshes_[m];
    Vec3 s{};
    double count = 0;
    for (const auto& records : mesh_lists_[m].per_particle)
      for (const auto& r : records) {
        s += r.force_on_mesh_N;
        count += 1;
        if (mw.wear_enabled)
          mw.wear.accumulate(r.triangle, r.shear_work_J, r.normal_impulse_N_s, r.force_sliding_J, r.rolling_work_J);
      }
    mw.contact_force_N = s;
    mw.contact_count = count;
  }
}

}  // namespace regocal
