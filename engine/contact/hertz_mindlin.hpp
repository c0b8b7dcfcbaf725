#pragma once
// Hertz normal force with viscous damping, and Mindlin's tangential stiffness (seed section 2.6.3).
//   a   = sqrt(R* d)                                  (contact radius)
//   F_n = 4/3 E* sqrt(R*) d^1.5 = k_n d, k_n = 4/3 E* a  (elastic, Hertz 1882; k_n the secant stiffness)
//   S_n = 2 E* sqrt(R* d) = 2 E* a                    (normal tangent stiffness)
//   F_d = -2 sqrt(5/6) beta sqrt(S_n m*) v_n          (damping; beta < 0 for e < 1)
//   S_t = 8 G* sqrt(R* d) = 8 G* a                    (Mindlin tangential stiffness)
// Each formula is written once, here; the contact composer (contact_force.hpp), the energy
// bookkeeping and the tests call these. The operation order of each is part of the engine's
// results (bitwise reproducible runs, tests/engine/golden_forces_test.cpp): keep it.
#include <cmath>

#include "engine/contact/pair_law.hpp"

namespace regocal {

inline constexpr double kSqrt5over6 = 0.91287092917527685576;  // sqrt(5/6)

// Contact radius a of a Hertz contact at overlap d >= 0.
inline double hertz_contact_radius_m(double radius_eff_m, double overlap_m) { return std::sqrt(radius_eff_m * overlap_m); }

// Secant stiffness k_n = F_n / d = 4/3 E* a [N/m] (the EPSD rolling stiffness is built on it).
inline double hertz_secant_stiffness_N_m(double effective_youngs_Pa, double contact_radius_m) {
  return (4.0 / 3.0) * effective_youngs_Pa * contact_radius_m;
}

// Normal tangent stiffness S_n = dF_n/dd = 2 E* a [N/m] (the damping is built on it).
inline double hertz_normal_stiffness_N_m(double effective_youngs_Pa, double contact_radius_m) {
  return 2.0 * effective_youngs_Pa * contact_radius_m;
}

// Mindlin tangential stiffness S_t = 8 G* a [N/m] (no-slip, as LIGGGHTS `tangential history`).
inline double mindlin_tangential_stiffness_N_m(double effective_shear_Pa, double contact_radius_m) {
  return 8.0 * effective_shear_Pa * contact_radius_m;
}

// Elastic Hertz force k_n d at contact radius a (a = hertz_contact_radius_m(R*, d)).
inline double hertz_force_at_contact_radius_N(double effective_youngs_Pa, double contact_radius_m, double overlap_m) {
  return hertz_secant_stiffness_N_m(effective_youngs_Pa, contact_radius_m) * overlap_m;
}

// Elastic Hertz force for overlap d >= 0.
inline double hertz_elastic_force_N(double effective_youngs_Pa, double radius_eff_m, double overlap_m) {
  return hertz_force_at_contact_radius_N(effective_youngs_Pa, hertz_contact_radius_m(radius_eff_m, overlap_m), overlap_m);
}

// Elastic energy stored at overlap d: the integral of the Hertz force, 8/15 E* sqrt(R*) d^2.5.
inline double hertz_elastic_energy_J(double effective_youngs_Pa, double radius_eff_m, double overlap_m) {
  return (8.0 / 15.0) * effective_youngs_Pa * std::sqrt(radius_eff_m * overlap_m) * overlap_m * overlap_m;
}

// Viscous damping coefficient [N s/m] for a given normal (or tangential) tangent stiffness.
inline double viscous_damping_N_s_m(double damping_beta, double stiffness_N_m, double mass_eff_kg) {
  return -2.0 * kSqrt5over6 * damping_beta * std::sqrt(stiffness_N_m * mass_eff_kg);
}

}  // namespace regocal
