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
// x^4/R - c x - d = 0 with x = sqrt(a), c = sqrt(2 pi w / E*), on the stable branch. The solvers
// work on R times that function, g(x) = x^4 - C x - D with C = c R, D = d R (the same root), which
// costs one division per iteration instead of three.
//
// `previous_radius_m` (> 0) is the contact radius of the same contact at the last step. The radius
// changes little per step, so an iteration started there converges in a few steps; Halley's method
// (cubic convergence; g'' = 12 x^2 and g''' = 24 x cost a few multiplications) needs 2.0 iterations
// per call on the repose heap where Newton needed 3.6 (docs/benchmarks.md, "The JKR solve"). Without
// a warm start, or when the warm start fails (it can only leave the stable branch, g' -> 0, when the
// contact is about to separate), Newton runs from a start right of the root: g is convex in x, so
// from there it converges monotonically.
//
// When to stop: each method estimates the error its last step left, from its order of convergence
// (Newton e ~ g'' s^2 / (2 g'); Halley e ~ |3 g''^2 - 2 g' g'''| |s|^3 / (12 g'^2)), and stops when
// twice that is below 1e-15 x. Testing the step itself (|s| <= 1e-13 x, engine 0.4.0) cost one
// more iteration, which only confirmed the answer. The estimates are compared without a division.
//
// The pair-law constants c and sqrt(pi gamma E*) have their own functions: make_pair_law stores them
// in the PairLaw (pair_law.hpp), so the contact loop does not pay a division and two square roots per
// contact and step for them; the *_from_* forms take them precomputed (the same bits either way).
inline double jkr_radius_coefficient_sqrt_m(double effective_youngs_Pa, double surface_energy_J_m2) {
  const double w = 2.0 * surface_energy_J_m2;
  return std::sqrt(2.0 * M_PI * w / effective_youngs_Pa);
}

// One iteration of each solver on g(x) = x^4 - C x - D. Each returns false where x is off the stable
// branch (g' <= 0) or, for Halley, where its step is undefined; `converged` says the step left an
// error below the tolerance above.
struct JkrQuartic {
  double C, D;
  [[gnu::always_inline]] bool newton_step(double& x, bool& converged) const {
    const double x2 = x * x, x3 = x2 * x;
    const double g = x3 * x - C * x - D, gp = 4.0 * x3 - C;
    if (!(gp > 0)) return false;
    const double step = g / gp;
    x -= step;
    converged = 12.0 * x2 * (step * step) <= 1e-15 * x * gp;  // 2 e <= 1e-15 x
    return true;
  }
  [[gnu::always_inline]] bool halley_step(double& x, bool& converged) const {
    const double x2 = x * x, x3 = x2 * x;
    const double g = x3 * x - C * x - D, gp = 4.0 * x3 - C, gpp = 12.0 * x2;
    const double den = gp * gp - 0.5 * g * gpp;
    if (!(gp > 0) || !(den > 0)) return false;
    const double step = g * gp / den;
    const double error_coefficient = std::abs(3.0 * gpp * gpp - 48.0 * x * gp);  // |3 g''^2 - 2 g' g'''|
    x -= step;
    converged = error_coefficient * (std::abs(step) * step * step) <= 6e-15 * x * (gp * gp);  // 2 e <= 1e-15 x
    return true;
  }
};

// x = sqrt(a), the root itself: the force below needs it, and a = x^2.
inline double jkr_sqrt_contact_radius_from_coefficient_m05(double overlap_m, double radius_eff_m, double c,
                                                           double previous_radius_m) {
  const JkrQuartic q{c * radius_eff_m, overlap_m * radius_eff_m};
  bool converged = false;
  double x = 0;
  if (previous_radius_m > 0) {
    x = std::sqrt(previous_radius_m);
    for (int it = 0; it < 6 && !converged; ++it)
      if (!q.halley_step(x, converged)) break;
    if (converged && x > 0) return x;
  }
  const double xa = std::cbrt(c * radius_eff_m);  // root for d = 0
  const double xb = std::sqrt(std::sqrt(radius_eff_m * std::max(overlap_m, 0.0)));
  // (xa + xb)^4 / R >= c (xa + xb) + d: right of the root, where Newton converges monotonically.
  x = xa + xb;
  converged = false;
  for (int it = 0; it < 60 && !converged; ++it)
    if (!q.newton_step(x, converged)) break;
  return x;
}

inline double jkr_contact_radius_from_coefficient_m(double overlap_m, double radius_eff_m, double c,
                                                    double previous_radius_m) {
  const double x = jkr_sqrt_contact_radius_from_coefficient_m05(overlap_m, radius_eff_m, c, previous_radius_m);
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

// Total (elastic + adhesive) JKR normal force at contact radius a; positive = repulsive (eq 2.44).
inline double jkr_normal_force_N(double contact_radius_m, double radius_eff_m, double effective_youngs_Pa,
                                 double surface_energy_J_m2) {
  const double a = contact_radius_m;
  return 4.0 * effective_youngs_Pa * a * a * a / (3.0 * radius_eff_m) -
         4.0 * jkr_adhesion_coefficient_N_m1_5(effective_youngs_Pa, surface_energy_J_m2) * a * std::sqrt(a);
}

// The same force at a root x = sqrt(a) of the JKR relation for overlap d, where a^2 / R* = d + c x:
//   F = 4 E* a (d + c x) / 3 - 4 sqrt(pi gamma E*) a x,
// which needs neither the division by R* nor the square root of a (the contact loop's form; equal
// to eq 2.44 to rounding: tests/engine/contact_impact_test.cpp).
inline double jkr_normal_force_at_root_N(double sqrt_contact_radius_m05, double overlap_m, double radius_coefficient_sqrt_m,
                                         double effective_youngs_Pa, double adhesion_coefficient_N_m1_5) {
  const double x = sqrt_contact_radius_m05, a = x * x;
  return a * ((4.0 / 3.0) * effective_youngs_Pa * (overlap_m + radius_coefficient_sqrt_m * x) - 4.0 * adhesion_coefficient_N_m1_5 * x);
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
