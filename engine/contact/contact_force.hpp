#pragma once
// One contact, all sub-models together: normal (Hertz or JKR) + viscous damping + Mindlin tangential
// with history + EPSD rolling. A material pair's PairLaw picks the sub-models; the branches are on
// per-pair constants, so the hot loop runs without virtual calls. The caller supplies the contact
// geometry (particle-particle or particle-wall alike) and turns the tangential force into torques.
#include <cstdint>

#include "engine/contact/hertz_mindlin.hpp"
#include "engine/contact/jkr.hpp"
#include "engine/contact/pair_law.hpp"
#include "engine/contact/rolling_epsd.hpp"
#include "engine/contact/tangential_mindlin.hpp"

namespace regocal {

// State kept per contact across steps (the contact "history").
struct ContactHistory {
  Vec3 tangential_spring_m;
  Vec3 rolling_torque_Nm;
  double jkr_contact_radius_m = 0;  // warm start of the JKR solve
  std::uint8_t touching = 0;  // in contact at the last step (JKR contacts persist in tension)
  std::uint8_t sliding = 0;   // Coulomb state at the last step
};

struct ContactGeometry {
  Vec3 normal;                  // unit, from the other body towards this particle
  double overlap_m = 0;         // r_i + r_j - distance (negative: separated)
  Vec3 relative_velocity_m_s;   // of this particle's contact point minus the other body's
  Vec3 relative_spin_rad_s;     // w_i - w_j (w_i for a wall that does not rotate)
  double radius_eff_m = 0;      // R* = r_i r_j / (r_i + r_j); r_i for a wall
  double mass_eff_kg = 0;       // m* = m_i m_j / (m_i + m_j); m_i for a wall
  // Equivalent rolling inertia about the contact, [1/(I_i + m_i r_i^2) + 1/(I_j + m_j r_j^2)]^-1
  // (Ai et al. 2011); only the viscous part of EPSD rolling uses it.
  double rolling_inertia_kg_m2 = 0;
};

struct ContactForce {
  Vec3 force_N;               // on this particle (normal + tangential)
  Vec3 tangential_force_N;    // its tangential part (for torques, wear)
  Vec3 rolling_torque_Nm;     // on this particle (the other body gets the opposite)
  double normal_force_N = 0;  // signed: positive repulsive
  double elastic_energy_J = 0;
};

// Largest separation at which a pair with this law can still be in contact (JKR tension).
inline double contact_range_m(const PairLaw& law, double radius_eff_m) {
  return law.adhesion == AdhesionModel::Jkr && law.surface_energy_J_m2 > 0
             ? jkr_separation_distance_m(radius_eff_m, law.effective_youngs_Pa, law.surface_energy_J_m2)
             : 0.0;
}

// Computes the contact force; returns false (and clears the history) when the bodies are not in contact.
[[gnu::always_inline]] inline bool contact_force(const PairLaw& law, const ContactGeometry& g, ContactHistory& h, double dt_s,
                          ContactForce& out) {
  const bool jkr = law.adhesion == AdhesionModel::Jkr && law.surface_energy_J_m2 > 0;
  double contact_radius_m, elastic_N, friction_normal_N;
  if (!jkr) {
    if (g.overlap_m <= 0) {
      h = ContactHistory{};
      return false;
    }
    contact_radius_m = std::sqrt(g.radius_eff_m * g.overlap_m);
    elastic_N = (4.0 / 3.0) * law.effective_youngs_Pa * contact_radius_m * g.overlap_m;
    out.elastic_energy_J = 0.4 * elastic_N * g.overlap_m;  // 8/15 E* sqrt(R) d^2.5
  } else {
    // A JKR contact forms on touching and persists in tension down to -d_sep.
    // (d_sep costs a cube root: only evaluated for contacts in tension.)
    if (g.overlap_m <= 0 &&
        !(h.touching && g.overlap_m > -jkr_separation_distance_m(g.radius_eff_m, law.effective_youngs_Pa,
                                                                 law.surface_energy_J_m2))) {
      h = ContactHistory{};
      return false;
    }
    contact_radius_m = jkr_contact_radius_m(g.overlap_m, g.radius_eff_m, law.effective_youngs_Pa, law.surface_energy_J_m2,
                                            h.touching ? h.jkr_contact_radius_m : 0.0);
    h.jkr_contact_radius_m = contact_radius_m;
    elastic_N = jkr_normal_force_N(contact_radius_m, g.radius_eff_m, law.effective_youngs_Pa, law.surface_energy_J_m2);
    out.elastic_energy_J = 0;  // not tracked for adhesive contacts
  }
  h.touching = 1;

  const double v_n = dot(g.relative_velocity_m_s, g.normal);
  const double normal_stiffness = 2.0 * law.effective_youngs_Pa * contact_radius_m;  // S_n
  const double c_n = viscous_damping_N_s_m(law.damping_beta, normal_stiffness, g.mass_eff_kg);
  // S_t / S_n = 4 G* / E* for every overlap, so the tangential dashpot follows from the normal one
  // without a second square root: c_t = c_n sqrt(S_t / S_n).
  const double normal_N = elastic_N - c_n * v_n;
  // Friction and rolling limits scale with the normal load; with adhesion, with the load plus twice
  // the pull-off force (Thornton & Yin 1991), so an adhesive contact in tension still has friction.
  friction_normal_N = jkr ? std::abs(elastic_N + 2.0 * jkr_pull_off_force_N(g.radius_eff_m, law.surface_energy_J_m2))
                          : std::abs(normal_N);

  const Vec3 v_t = g.relative_velocity_m_s - v_n * g.normal;
  const double tangential_stiffness = 8.0 * law.effective_shear_Pa * contact_radius_m;  // S_t
  const double c_t = c_n * law.tangential_damping_scale;
  bool sliding = h.sliding != 0;
  Vec3 f_t = mindlin_tangential_force_N(h.tangential_spring_m, sliding, g.normal, v_t, dt_s, tangential_stiffness, c_t,
                                        friction_normal_N, law.static_friction, law.dynamic_friction);
  h.sliding = sliding ? 1 : 0;
  out.elastic_energy_J += 0.5 * tangential_stiffness * norm2(h.tangential_spring_m);

  if (law.rolling != RollingModel::None && law.rolling_friction > 0) {
    const Vec3 roll = g.relative_spin_rad_s - dot(g.relative_spin_rad_s, g.normal) * g.normal;
    const double secant_stiffness = (4.0 / 3.0) * law.effective_youngs_Pa * contact_radius_m;  // F_hertz / d
    const double k_r = epsd_rolling_stiffness_Nm_rad(law.rolling, secant_stiffness, tangential_stiffness,
                                                     g.radius_eff_m, law.rolling_friction);
    out.rolling_torque_Nm = epsd_rolling_torque_Nm(h.rolling_torque_Nm, g.normal, roll, dt_s, k_r, friction_normal_N,
                                                   g.radius_eff_m, g.rolling_inertia_kg_m2, law.rolling_friction,
                                                   law.rolling_damping_ratio);
  } else {
    out.rolling_torque_Nm = Vec3{};
  }
  out.normal_force_N = normal_N;
  out.tangential_force_N = f_t;
  out.force_N = normal_N * g.normal + f_t;
  return true;
}

}  // namespace regocal
