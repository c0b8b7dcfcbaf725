#pragma once
// The contact law of one material pair, as a combination of small sub-models (the way LAMMPS
// `pair granular` composes normal / damping / tangential / adhesion / rolling): each part is a
// free function in its own header, and this struct holds the constants they need, derived once
// from the material data so the hot loop does no table look-ups or virtual calls.
#include <cstdint>

namespace regocal {

enum class AdhesionModel : std::uint8_t { None, Jkr };
// EPSD rolling springs differ in their stiffness k_r (the cap mu_r R* |F_n| is the same):
//  Epsd:  k_r = 2.25 k_n mu_r^2 R*^2, k_n = F_n / d the Hertz secant stiffness (Ai, Chen, Rotter &
//         Ooi 2011, eq. 8; LIGGGHTS `rolling_friction epsd`);
//  Epsd2: k_r = k_t R*^2, k_t = 8 G* a the Mindlin tangential stiffness (Wensrich & Katterfeld 2012;
//         LIGGGHTS `rolling_friction epsd2`). At mu_r = 0.1 this spring is ~60x stiffer than Epsd's,
//         so a contact mobilises its rolling torque after ~60x less rotation.
enum class RollingModel : std::uint8_t { None, Epsd, Epsd2 };

struct PairLaw {
  // Elastic constants of the pair (Hertz 1882; Mindlin 1949).
  double effective_youngs_Pa = 0;  // E* = 1 / ((1-nu1^2)/E1 + (1-nu2^2)/E2)
  double effective_shear_Pa = 0;   // G* = 1 / (2(2-nu1)(1+nu1)/E1 + 2(2-nu2)(1+nu2)/E2)
  // Damping: beta = ln e / sqrt(ln^2 e + pi^2) (seed section 2.6.3), negative for e < 1.
  double restitution = 0.5;
  double damping_beta = 0;
  double tangential_damping_scale = 0;  // sqrt(S_t / S_n) = sqrt(4 G* / E*)
  // Coulomb: sticking up to mu_s |F|, sliding at mu_d |F| (mu_d <= mu_s).
  double static_friction = 0.5;
  double dynamic_friction = 0.5;
  // Rolling resistance (EPSD, Ai et al. 2011): torque capped at mu_r R* |F_n|.
  RollingModel rolling = RollingModel::None;
  double rolling_friction = 0;
  double rolling_damping_ratio = 0;  // viscous part of EPSD (0: purely elastic-plastic)
  // Adhesion (JKR, Johnson-Kendall-Roberts 1971) from the surface energy gamma of each surface;
  // the work of adhesion is w = 2 gamma (engine/contact/jkr.hpp; docs/engine.md, "Contact law").
  AdhesionModel adhesion = AdhesionModel::None;
  double surface_energy_J_m2 = 0;
  // Derived from E* and gamma by make_pair_law, once per pair instead of per contact and step
  // (jkr.hpp: jkr_radius_coefficient_sqrt_m, jkr_adhesion_coefficient_N_m1_5).
  double jkr_radius_coefficient_sqrt_m = 0;
  double jkr_adhesion_coefficient_N_m1_5 = 0;
};

// True when the pair's normal law is JKR (gamma = 0 selects plain Hertz: bitwise the Hertz run).
inline bool uses_jkr(const PairLaw& law) { return law.adhesion == AdhesionModel::Jkr && law.surface_energy_J_m2 > 0; }

// ln e / sqrt(ln^2 e + pi^2): the damping ratio of a linear oscillator with restitution e, which,
// used with the Hertz tangent stiffness, reproduces e exactly for the Hertz law (Tsuji 1992;
// tests/engine/contact_impact_test.cpp checks it to 2%).
double damping_beta_from_restitution(double restitution);

}  // namespace regocal
