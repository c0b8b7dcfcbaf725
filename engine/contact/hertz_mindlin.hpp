#pragma once
// Hertz normal force with viscous damping, and Mindlin's tangential stiffness (seed section 2.6.3).
//   F_n = 4/3 E* sqrt(R*) d^1.5                       (elastic, Hertz 1882)
//   S_n = 2 E* sqrt(R* d) = 2 E* a                    (normal tangent stiffness, a = contact radius)
//   F_d = -2 sqrt(5/6) beta sqrt(S_n m*) v_n          (damping; beta < 0 for e < 1)
//   S_t = 8 G* sqrt(R* d) = 8 G* a                    (Mindlin tangential stiffness)
#include <cmath>

#include "engine/contact/pair_law.hpp"

namespace regocal {

inline constexpr double kSqrt5over6 = 0.91287092917527685576;  // sqrt(5/6)

// Elastic Hertz force for overlap d >= 0.
inline double hertz_elastic_force_N(double effective_youngs_Pa, double radius_eff_m, double overlap_m) {
  return (4.0 / 3.0) * effective_youngs_Pa * std::sqrt(radius_eff_m * overlap_m) * overlap_m;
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
