#pragma once
// Elastic-plastic spring-dashpot rolling resistance (EPSD; Ai, Chen, Rotter & Ooi 2011). The rolling
// spring torque grows with the relative rolling rotation at stiffness k_r (two published choices,
// see RollingModel in pair_law.hpp) and is capped at mu_r R* |F_n| (full mobilisation: a constant
// resisting torque while rolling). With spheres this is how the effect of particle angularity on
// heaps is represented.
#include <cmath>

#include "engine/contact/pair_law.hpp"
#include "engine/core/vec3.hpp"

namespace regocal {

// Rolling stiffness k_r [N m / rad] of the two EPSD variants (pair_law.hpp, RollingModel).
//  secant_stiffness_N_m: k_n = F_n / d; tangential_stiffness_N_m: k_t = 8 G* a.
inline double epsd_rolling_stiffness_Nm_rad(RollingModel model, double secant_stiffness_N_m,
                                            double tangential_stiffness_N_m, double radius_eff_m,
                                            double rolling_friction) {
  const double r2 = radius_eff_m * radius_eff_m;
  return model == RollingModel::Epsd2 ? tangential_stiffness_N_m * r2
                                      : 2.25 * secant_stiffness_N_m * rolling_friction * rolling_friction * r2;
}

// Updates the stored rolling torque (on particle i) for one step and returns it.
//  rolling_rate: (w_i - w_j) projected on the tangent plane [rad/s]; normal: unit contact normal;
//  k_r: rolling stiffness [N m / rad].
//  dissipated_J: the energy this step dissipates [J] (never negative). The spring is elastic, so
//  what it stores is not counted; what is dissipated is the plastic part (the step's rotation
//  beyond the cap, (|M_trial| - cap) / k_r, at the limit torque cap: the return-mapping energy of
//  an elastic-perfectly-plastic spring) and the viscous part c_r |w|^2 dt. (|M . w| dt would count
//  the spring's loading and unloading as well: energy that is given back.)
inline Vec3 epsd_rolling_torque_Nm(Vec3& spring_torque_Nm, const Vec3& normal, const Vec3& rolling_rate_rad_s,
                                   double dt_s, double k_r, double normal_force_N, double radius_eff_m,
                                   double rolling_inertia_kg_m2, double rolling_friction, double damping_ratio,
                                   double& dissipated_J) {
  const double mu_r = rolling_friction;
  // Keep the stored torque in the current tangent plane (the contact normal turns).
  spring_torque_Nm -= dot(spring_torque_Nm, normal) * normal;
  spring_torque_Nm -= (k_r * dt_s) * rolling_rate_rad_s;
  const double cap = mu_r * radius_eff_m * std::abs(normal_force_N);
  const double mag2 = norm2(spring_torque_Nm);
  Vec3 torque = spring_torque_Nm;
  if (mag2 > cap * cap) {
    // Fully mobilised: plastic rolling at the limit torque, no viscous part (Ai et al. 2011).
    const double mag = std::sqrt(mag2);
    dissipated_J = k_r > 0 ? cap * (mag - cap) / k_r : 0.0;
    spring_torque_Nm *= cap / mag;
    return spring_torque_Nm;
  }
  dissipated_J = 0.0;
  if (damping_ratio > 0) {
    // Critical rolling damping 2 sqrt(k_r I_r) times the damping ratio (Ai et al. 2011, eq. 11).
    const double c_r = 2.0 * damping_ratio * std::sqrt(k_r * rolling_inertia_kg_m2);
    torque -= c_r * rolling_rate_rad_s;
    dissipated_J = c_r * norm2(rolling_rate_rad_s) * dt_s;
  }
  return torque;
}

}  // namespace regocal
