#pragma once
// One contact, all sub-models together: normal (Hertz or JKR) + viscous damping + Mindlin tangential
// with history + EPSD rolling. A material pair's PairLaw picks the sub-models; the branches are on
// per-pair constants, so the hot loop runs without virtual calls. The caller supplies the contact
// geometry (particle-particle or particle-wall alike) and turns the tangential force into torques.
// The composer holds no formula of its own: every force and stiffness comes from the sub-model
// headers (hertz_mindlin, jkr, tangential_mindlin, rolling_epsd), as LAMMPS' granular_model.cpp
// calls its gran_sub_mod_* classes. A new sub-model goes into its own header and one branch here.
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
  // (Ai et al. 2011); only the viscous part of EPSD rolling uses it (uses_rolling_inertia).
  double rolling_inertia_kg_m2 = 0;
};

struct ContactForce {
  Vec3 force_N;               // on this particle (normal + tangential)
  Vec3 tangential_force_N;    // its tangential part (for torques, wear)
  Vec3 rolling_torque_Nm;     // on this particle (the other body gets the opposite)
  double normal_force_N = 0;  // signed: positive repulsive
  double rolling_dissipated_J = 0;  // energy the rolling resistance dissipated this step (rolling_epsd.hpp)
};

// True when the law reads ContactGeometry::rolling_inertia_kg_m2 (only the viscous part of EPSD
// rolling does, rolling_torque_Nm below): the contact loops compute it (a division) only then.
inline bool uses_rolling_inertia(const PairLaw& law) {
  return law.rolling != RollingModel::None && law.rolling_friction > 0 && law.rolling_damping_ratio > 0;
}

// Largest separation at which a pair with this law can still be in contact (JKR tension).
inline double contact_range_m(const PairLaw& law, double radius_eff_m) {
  return uses_jkr(law) ? jkr_separation_distance_m(radius_eff_m, law.effective_youngs_Pa, law.surface_energy_J_m2) : 0.0;
}

// The elastic part of the normal sub-model: contact radius and elastic normal force.
struct ElasticNormal {
  double contact_radius_m = 0;
  double force_N = 0;  // Hertz, or JKR elastic + adhesive (negative in tension)
};

// Normal sub-model (Hertz, or JKR when the law has adhesion). Returns false (and clears the
// history) when the bodies are not in contact; a JKR contact forms on touching and persists in
// tension down to -d_sep, warm-starting its contact radius from the history.
[[gnu::always_inline]] inline bool elastic_normal(const PairLaw& law, const ContactGeometry& g, ContactHistory& h,
                                                  ElasticNormal& out) {
  if (!uses_jkr(law)) {
    if (g.overlap_m <= 0) {
      h = ContactHistory{};
      return false;
    }
    out.contact_radius_m = hertz_contact_radius_m(g.radius_eff_m, g.overlap_m);
    out.force_N = hertz_force_at_contact_radius_N(law.effective_youngs_Pa, out.contact_radius_m, g.overlap_m);
  } else {
    // (d_sep costs a cube root: only evaluated for contacts in tension.)
    if (g.overlap_m <= 0 &&
        !(h.touching && g.overlap_m > -jkr_separation_distance_m(g.radius_eff_m, law.effective_youngs_Pa,
                                                                 law.surface_energy_J_m2))) {
      h = ContactHistory{};
      return false;
    }
    const double x = jkr_sqrt_contact_radius_from_coefficient_m05(g.overlap_m, g.radius_eff_m, law.jkr_radius_coefficient_sqrt_m,
                                                                  h.touching ? h.jkr_contact_radius_m : 0.0);
    out.contact_radius_m = x * x;
    h.jkr_contact_radius_m = out.contact_radius_m;
    out.force_N = jkr_normal_force_at_root_N(x, g.overlap_m, law.jkr_radius_coefficient_sqrt_m, law.effective_youngs_Pa,
                                             law.jkr_adhesion_coefficient_N_m1_5);
  }
  h.touching = 1;
  return true;
}

// The normal load the friction and rolling limits scale with: |F_n|; with adhesion, the elastic
// load plus twice the pull-off force (Thornton & Yin 1991), so an adhesive contact in tension
// still has friction.
inline double friction_normal_force_N(const PairLaw& law, const ContactGeometry& g, double elastic_N, double normal_N) {
  return uses_jkr(law) ? std::abs(elastic_N + 2.0 * jkr_pull_off_force_N(g.radius_eff_m, law.surface_energy_J_m2))
                       : std::abs(normal_N);
}

// Rolling sub-model (EPSD or EPSD2; zero torque without rolling friction).
[[gnu::always_inline]] inline Vec3 rolling_torque_Nm(const PairLaw& law, const ContactGeometry& g, ContactHistory& h,
                                                     double dt_s, double contact_radius_m, double tangential_stiffness_N_m,
                                                     double friction_normal_N, double& dissipated_J) {
  dissipated_J = 0.0;
  if (law.rolling == RollingModel::None || !(law.rolling_friction > 0)) return Vec3{};
  const Vec3 roll = g.relative_spin_rad_s - dot(g.relative_spin_rad_s, g.normal) * g.normal;
  const double k_r = epsd_rolling_stiffness_Nm_rad(law.rolling, hertz_secant_stiffness_N_m(law.effective_youngs_Pa, contact_radius_m),
                                                   tangential_stiffness_N_m, g.radius_eff_m, law.rolling_friction);
  return epsd_rolling_torque_Nm(h.rolling_torque_Nm, g.normal, roll, dt_s, k_r, friction_normal_N, g.radius_eff_m,
                                g.rolling_inertia_kg_m2, law.rolling_friction, law.rolling_damping_ratio, dissipated_J);
}

// The composer: normal (elastic + damping), tangential, rolling, in that order, each from its own
// sub-model header. Returns false (and clears the history) when the bodies are not in contact.
[[gnu::always_inline]] inline bool contact_force(const PairLaw& law, const ContactGeometry& g, ContactHistory& h, double dt_s,
                                                 ContactForce& out) {
  ElasticNormal elastic;
  if (!elastic_normal(law, g, h, elastic)) return false;
  const double a = elastic.contact_radius_m;

  const double v_n = dot(g.relative_velocity_m_s, g.normal);
  const double c_n = viscous_damping_N_s_m(law.damping_beta, hertz_normal_stiffness_N_m(law.effective_youngs_Pa, a), g.mass_eff_kg);
  const double normal_N = elastic.force_N - c_n * v_n;
  const double friction_normal_N = friction_normal_force_N(law, g, elastic.force_N, normal_N);

  // S_t / S_n = 4 G* / E* for every overlap, so the tangential dashpot follows from the normal one
  // without a second square root: c_t = c_n sqrt(S_t / S_n).
  const Vec3 v_t = g.relative_velocity_m_s - v_n * g.normal;
  const double tangential_stiffness = mindlin_tangential_stiffness_N_m(law.effective_shear_Pa, a);
  const double c_t = c_n * law.tangential_damping_scale;
  bool sliding = h.sliding != 0;
  const Vec3 f_t = mindlin_tangential_force_N(h.tangential_spring_m, sliding, g.normal, v_t, dt_s, tangential_stiffness, c_t,
                                              friction_normal_N, law.static_friction, law.dynamic_friction);
  h.sliding = sliding ? 1 : 0;

  out.rolling_torque_Nm = rolling_torque_Nm(law, g, h, dt_s, a, tangential_stiffness, friction_normal_N, out.rolling_dissipated_J);
  out.normal_force_N = normal_N;
  out.tangential_force_N = f_t;
  out.force_N = normal_N * g.normal + f_t;
  return true;
}

}  // namespace regocal
