#pragma once
// Rayleigh critical time step (seed eq 3.12): the time a Rayleigh surface wave needs to cross a
// particle, dt_R = pi r_min / (0.163 nu + 0.8766) * sqrt(rho / G). The run uses a fraction of it
// (seed eq 3.13 used 0.1; our default is 0.2); a fraction above 1 is refused.
#include <cmath>

namespace regocal {

inline double rayleigh_time_step_s(double radius_m, double density_kg_m3, double shear_modulus_Pa, double poisson_ratio) {
  return M_PI * radius_m / (0.163 * poisson_ratio + 0.8766) * std::sqrt(density_kg_m3 / shear_modulus_Pa);
}

}  // namespace regocal
