#pragma once
// A documented reduced model of the two lab experiments, used by the twin harness and the tests when
// a full DEM twin matrix is too expensive (hundreds of diagnoses). It reads the same config keys and
// writes the same result fields as the engine's `repose` and `pin_on_disc` (experiment names
// "reduced_repose" and "reduced_pin_on_disc", so a reduced run is never mistaken for a DEM run):
//  repose:  angles_deg.{h_over_r, bottom, top, side_left, side_right}, column_packing_fraction
//    bottom   = phi(mu_s) + 12 r + c - 2 w         phi: the seed's logistic law eq 4.1 (section 4.4.2)
//    h_over_r = phi(mu_s) - 6 + 8 r + 0.8 c + 2 w  (h/r reads ~6 deg below the bottom slope, Tables 3.9/4.10)
//    top      = phi(mu_s) - 10 + 4 r + 1.4 c + 5 w (apex ~10 deg below bottom: seed example 31.3 vs 41.1)
//    with r = 1 - exp(-mu_r / 0.2) (rolling resistance saturates), c = 272.61 deg/(mJ/m^2) (E - 1e-4 mJ/m^2)
//    (eq 4.2's slope, zero at the seed's 1e-7 J/m^2), w = relative width (r_max - r_min) / (r_max + r_min);
//    packing = 0.66 - 0.06 mu_s - 0.05 r - 0.4 (E_mJ - 1e-4) + 0.1 w.
//    These are the "stylised" coefficients: the rolling, cohesion and width terms chosen by hand to
//    give each effect its own signature over the read-outs. The "engine" set (config field
//    "coefficients": "engine") has the same form with every coefficient fitted to the DEM's own
//    heaps (bench/reduced_lab_signatures.sh: quick fidelity, one change from the twin's base per
//    cell, 6 common seeds; docs/diagnosis.md, "The reduced model refitted to the engine"), each
//    read-out's seed scatter the engine's pooled seed sd.
//  pin_on_disc: cof_steady = 0.05 + 0.4 mu_pin; shear work rate W' = cof * 12.8 N (0.2 MPa on 8 x 8 mm);
//    predicted_mass_change_g.Rk = -rho_PTFE k W' s_k (Archard on shear work, s = 12, 36, 90, 180 m);
//    pin_displacement_m = k W' s_run / A_pin over the simulated 10 mm;
//    predicted_pin_displacement_m.Rk = k W' s_k / A_pin (the worn height at the end of run k, the
//    displacement time series the lab records, read at the run lengths).
// Seed-to-seed scatter: normal, sd 0.4 deg per angle, 0.003 packing, 0.005 cof, 2 % of the mass change,
// seeded by the config (seed and parameters) like a DEM run.
#include <string>

#include "engine/evaluator/evaluator.hpp"

namespace regocal {

// One read-out of the reduced repose model:
//   y = offset + friction_scale phi(mu_s) + friction_linear mu_s + rolling (1 - exp(-mu_r / s_r))
//       + cohesion (E_mJ_m2^p - 1e-4^p) + width w^q,   phi: the seed's logistic law eq 4.1,
// with the set's shapes s_r, p and q (ReducedReposeCoefficients); the effect terms are passed in.
struct ReducedReadout {
  double offset = 0, friction_scale = 0, friction_linear = 0;
  double rolling = 0;   // at full saturation
  double cohesion = 0;  // per unit of E_mJ_m2^p - 1e-4^p, E the (lab-scale) surface energy in mJ/m^2
  double width = 0;     // per unit of w^q, w the relative width
  double seed_sd = 0;   // seed-to-seed scatter of one run (normal)
  // phi: eq 4.1 at mu_s (the same for every read-out of one config, so computed once by the caller).
  double at(double phi, double mu_s, double rolling_term, double cohesion_term, double width_term) const;
};

struct ReducedReposeCoefficients {
  std::string name;
  ReducedReadout h_over_r, bottom, top, packing;  // angles in deg, packing as a fraction
  double rolling_saturation = 0.2;  // s_r
  double cohesion_exponent = 1.0;   // p
  double width_exponent = 1.0;      // q
};

// The coefficient set named `set` ("stylised" or "engine"); ConfigError for another name.
const ReducedReposeCoefficients& reduced_repose_coefficients(const std::string& set);

// The noise-free response of a config; `seed_scatter` adds the seeded scatter.
json reduced_lab_result(const json& config, bool seed_scatter);

class ReducedLabEvaluator final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext& context) override;
  int calls = 0;
};

}  // namespace regocal
