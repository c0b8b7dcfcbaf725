// Pass 1 of the force computation (docs/engine.md, "Parallel and deterministic"): every listed pair
// once, its force and torque added to the first particle, the reaction stored per contact; and the
// first step of pass 2, which gathers those reactions onto the second particles in pair order.
// Histories and reactions are kept only for pairs in contact (engine/contact/contact_pool.hpp).
#include <algorithm>
#include <cmath>
#include <omp.h>

#include "engine/system/system.hpp"

namespace regocal {

void System::add_pair_forces(StepStats& tally) {
  Particles& p = particles_;
  const std::size_t n = p.size();
  const double dt = settings_.time_step_s;
  PairList& pl = neighbors_.pairs();
  std::size_t contacts = 0;
  double max_ratio = 0;
#pragma omp parallel for schedule(static) num_threads(settings_.threads) reduction(+ : contacts) reduction(max : max_ratio)
  for (std::size_t i = 0; i < n; ++i) {
    const int thread = omp_get_thread_num();
    Vec3 f_i{}, t_i{};
    const Vec3 x_i = p.position_m[i], v_i = p.velocity_m_s[i], w_i = p.angular_velocity_rad_s[i];
    const double r_i = p.radius_m[i], inv_m_i = p.inv_mass_1_kg[i];
    for (std::uint32_t k = pl.row_start[i]; k < pl.row_start[i + 1]; ++k) {
      const std::uint32_t j = pl.partner[k];
      const Vec3 d = x_i - p.position_m[j];
      const double r_j = p.radius_m[j];
      const double dist2 = norm2(d);
      const double touch = r_i + r_j + range_m_;
      // Idle neighbour pairs cost their distance and a slot index: no history is read for them.
      const std::uint32_t slot = pl.contact[k];
      if (dist2 >= touch * touch && slot == kNoContact) continue;
      const double dist = std::sqrt(dist2);
      ContactGeometry g;
      g.normal = d * (1.0 / dist);
      g.overlap_m = r_i + r_j - dist;
      const double a_i = r_i - 0.5 * std::max(g.overlap_m, 0.0), a_j = r_j - 0.5 * std::max(g.overlap_m, 0.0);
      const Vec3 w_j = p.angular_velocity_rad_s[j];
      g.relative_velocity_m_s = (v_i - a_i * cross(w_i, g.normal)) - (p.velocity_m_s[j] + a_j * cross(w_j, g.normal));
      g.relative_spin_rad_s = w_i - w_j;
      g.radius_eff_m = r_i * r_j / (r_i + r_j);
      g.mass_eff_kg = 1.0 / (inv_m_i + p.inv_mass_1_kg[j]);  // m_i m_j / (m_i + m_j) in one division
      const PairLaw& law = materials_.pair(p.material[i], p.material[j]);
      if (uses_rolling_inertia(law)) {
        const double m_i = 1.0 / inv_m_i, m_j = 1.0 / p.inv_mass_1_kg[j];
        const double ri_i = solid_sphere_rolling_inertia_kg_m2(m_i, r_i), ri_j = solid_sphere_rolling_inertia_kg_m2(m_j, r_j);
        g.rolling_inertia_kg_m2 = ri_i * ri_j / (ri_i + ri_j);
      }
      ContactForce cf;
      ContactHistory fresh;  // a contact that begins now starts from the empty history
      ContactHistory& h = slot != kNoContact ? pl.history[slot] : fresh;
      if (!contact_force(law, g, h, dt, cf)) {
        if (slot != kNoContact) pair_events_[thread].ended.push_back(k);
        continue;
      }
      ++contacts;
      max_ratio = std::max(max_ratio, g.overlap_m / std::min(r_i, r_j));
      const Vec3 n_x_ft = cross(g.normal, cf.tangential_force_N);
      f_i += cf.force_N;
      t_i += cf.rolling_torque_Nm - a_i * n_x_ft;
      const Reaction reaction{-cf.force_N, -cf.rolling_torque_Nm - a_j * n_x_ft};
      if (slot != kNoContact) {
        pair_reaction_[slot] = reaction;
      } else {
        pair_events_[thread].began.emplace_back(k, h);
        pair_began_reaction_[thread].push_back(reaction);
      }
    }
    p.force_N[i] = f_i;
    p.torque_N_m[i] = t_i;
  }
  apply_contact_events(pair_events_, pl.contact, pl.history, [&](std::size_t t, std::size_t k, std::uint32_t s) {
    if (s >= pair_reaction_.size()) pair_reaction_.resize(pl.history.capacity());
    pair_reaction_[s] = pair_began_reaction_[t][k];
  });
  for (auto& r : pair_began_reaction_) r.clear();
  tally.contacts += contacts;
  tally.max_overlap_ratio = std::max(tally.max_overlap_ratio, max_ratio);
}

void System::gather_pair_reactions() {
  Particles& p = particles_;
  const std::size_t n = p.size();
  const PairList& pl = neighbors_.pairs();
#pragma omp for schedule(static) nowait
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 f = p.force_N[i], t = p.torque_N_m[i];
    for (std::uint32_t q = pl.incoming_start[i]; q < pl.incoming_start[i + 1]; ++q) {
      const std::uint32_t s = pl.contact[pl.incoming_pair[q]];
      if (s == kNoContact) continue;
      f += pair_reaction_[s].force_N;
      t += pair_reaction_[s].torque_N_m;
    }
    p.force_N[i] = f;
    p.torque_N_m[i] = t;
  }
}

}  // namespace regocal
