#pragma once
// JKR adhesion (Johnson, Kendall & Roberts 1971; seed eqs 2.44-2.45, 3.1-3.3).
//
// Convention: gamma is the surface energy of ONE surface [J/m^2]; the work of adhesion of the pair
// is w = 2 gamma (as in EDEM and the seed's eq 2.44). Engines that take the work of adhesion as
// their input (some LIGGGHTS/LAMMPS models) need 2 gamma there. With a = contact radius:
//   F(a) = 4 E* a^3 / (3 R*) - sqrt(8 pi w E* a^3) = 4 E* a^3 / (3 R*) - 4 sqrt(pi gamma E*) a^1.5  (eq 2.44)
//   d(a) = a^2 / R* - sqrt(2 pi w a / E*)         = a^2 / R* - 2 sqrt(pi gamma a / E*)
// (the seed prints 4 sqrt(...) in eq 2.45; with w = 2 gamma the JKR relation has 2 sqrt(...), which is
// what makes F(a), d(a) one consistent energy balance). Pull-off force (force-controlled) = 3/2 pi w R*
// = 3 pi gamma R*; a contact formed on touching persists in tension until d < -d_sep,
//   d_sep = 3/4 (pi^2 w^2 R* / E*^2)^(1/3)   (the displacement-controlled separation point, da/dd -> inf).
#include <cmath>

namespace regocal {

// The JKR contact radius for overlap d (may be negative down to -d_sep): the root of
// x^4/R - c x - d = 0 with x = sqrt(a), c = sqrt(2 pi w / E*), on the stable branch. The function is
// convex in x, so Newton's method from a start right of the root converges monotonically.
//
// `previous_radius_m` (> 0) is the contact radius of the same contact at the last step: the radius
// changes little per step, so Newton started there needs one or two iterations instead of ~8 from
// the cold start. A warm start on the stable branch can only leave it when the contact is about to
// separate (f' -> 0); then the cold start is used.
//
// The pair-law constants c and sqrt(pi gamma E*) have their own functions: make_pair_law stores them
// in the PairLaw (pair_law.hpp), so the contact loop does not pay a division and two square roots per
// contact and step for them; the *_from_* forms take them precomputed (the same bits either way).
inline double jkr_radius_coefficient_sqrt_m(double effective_youngs_Pa, double surface_energy_J_m2) {
  const double w = 2.0 * surface_energy_J_m2;
  return std::sqrt(2.0 * M_PI * w / effective_youngs_Pa);
}

inline double jkr_contact_radius_from_coefficient_m(double overlap_m, double radius_eff_m, double c,
                                                    double previous_radius_m) {
  auto newton = [&](double x, int max_iterations, bool& ok) {
    for (int it = 0; it < max_iterations; ++it) {
      const double x3 = x * x * x;
      const double f = x3 * x / radius_eff_m - c * x - overlap_m;
      const double fp = 4.0 * x3 / radius_eff_m - c;
      if (!(fp > 0)) break;  // left the stable branch
      const double step = f / fp;
      x -= step;
      if (std::abs(step) <= 1e-13 * x) {
        ok = x > 0;
        return x;
      }
    }
    ok = false;
    return x;
  };
  bool ok = false;
  double x = 0;
  if (previous_radius_m > 0) x = newton(std::sqrt(previous_radius_m), 6, ok);
  if (!ok) {
    const double xa = std::cbrt(c * radius_eff_m);  // root for d = 0
    const double xb = std::sqrt(std::sqrt(radius_eff_m * std::max(overlap_m, 0.0)));
    // (xa + xb)^4 / R >= c (xa + xb) + d: right of the root, where Newton converges monotonically.
    x = newton(xa + xb, 60, ok);
  }
  return x * x;
}

inline double jkr_contact_radius_m(double overlap_m, double radius_eff_m, double effective_youngs_Pa,
                                   double surface_energy_J_m2, double previous_radius_m = 0.0) {
  return jkr_contact_radius_from_coefficient_m(
      overlap_m, radius_eff_m, jkr_radius_coefficient_sqrt_m(effective_youngs_Pa, surface_energy_J_m2), previous_radius_m);
}

// sqrt(pi gamma E*), the coefficient of the adhesive term of the force below [N / m^1.5].
inline double jkr_adhesion_coefficient_N_m1_5(double effective_youngs_Pa, double surface_energy_J_m2) {
  return std::sqrt(M_PI * surface_energy_J_m2 * effective_youngs_Pa);
}

// Total (elastic + adhesive) JKR normal force at contact radius a; positive = repulsive.
inline double jkr_normal_force_from_coefficient_N(double contact_radius_m, double radius_eff_m,
                                                  double effective_youngs_Pa, double adhesion_coefficient_N_m1_5) {
  const double a = contact_radius_m;
  return 4.0 * effective_youngs_Pa * a * a * a / (3.0 * radius_eff_m) - 4.0 * adhesion_coefficient_N_m1_5 * a * std::sqrt(a);
}

inline double jkr_normal_force_N(double contact_radius_m, double radius_eff_m, double effective_youngs_Pa,
                                 double surface_energy_J_m2) {
  return jkr_normal_force_from_coefficient_N(contact_radius_m, radius_eff_m, effective_youngs_Pa,
                                             jkr_adhesion_coefficient_N_m1_5(effective_youngs_Pa, surface_energy_J_m2));
}

// Magnitude of the force-controlled pull-off force 3 pi gamma R*.
inline double jkr_pull_off_force_N(double radius_eff_m, double surface_energy_J_m2) {
  return 3.0 * M_PI * surface_energy_J_m2 * radius_eff_m;
}

// Separation distance beyond which a JKR contact breaks (as a positive length).
inline double jkr_separation_distance_m(double radius_eff_m, double effective_youngs_Pa, double surface_energy_J_m2) {
  const double w = 2.0 * surface_energy_J_m2;
  return 0.75 * std::cbrt(M_PI * M_PI * w * w * radius_eff_m / (effective_youngs_Pa * effective_youngs_Pa));
}

}  // namespace regocal
