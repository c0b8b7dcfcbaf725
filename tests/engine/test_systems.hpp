#pragma once
// Small systems built in code for the physics tests.
#include "engine/materials/material_table.hpp"
#include "engine/system/system.hpp"
#include "engine/system/time_step.hpp"

namespace regocal::test {

struct PairProps {
  double restitution = 0.5, friction = 0.5, dynamic_friction = -1, rolling = 0, surface_energy_J_m2 = 0;
  double rolling_damping = 0;
  const char* rolling_model = "epsd";
};

// One material "a" (particles) and one "wall" material, with the same law for a-a and a-wall.
inline MaterialTable one_material_table(double E_Pa, double nu, double density, const PairProps& pp,
                                        double wall_E_Pa = 0) {
  json m = {{"a", {{"density_kg_m3", density}, {"youngs_modulus_Pa", E_Pa}, {"poisson_ratio", nu}}},
            {"wall", {{"density_kg_m3", 7800}, {"youngs_modulus_Pa", wall_E_Pa > 0 ? wall_E_Pa : E_Pa}, {"poisson_ratio", nu}}}};
  json law = {{"restitution", pp.restitution},
              {"sliding_friction", pp.friction},
              {"dynamic_friction", pp.dynamic_friction < 0 ? pp.friction : pp.dynamic_friction},
              {"rolling_friction", pp.rolling},
              {"rolling_damping_ratio", pp.rolling_damping},
              {"rolling_model", pp.rolling_model},
              {"surface_energy_J_m2", pp.surface_energy_J_m2}};
  json p = {{"a-a", law}, {"a-wall", law}};
  return MaterialTable::from_config(FieldReader(m, "materials", nullptr), FieldReader(p, "pairs", nullptr));
}

inline SystemSettings settings_for(double radius, double E_Pa, double nu, double density, double fraction,
                                   Vec3 gravity = {0, 0, 0}) {
  SystemSettings s;
  s.gravity_m_s2 = gravity;
  s.time_step_s = fraction * rayleigh_time_step_s(radius, density, E_Pa / (2 * (1 + nu)), nu);
  s.threads = 1;
  return s;
}

}  // namespace regocal::test
