#pragma once
// The tiny pin-on-disc slice the engine tests share: coarse particles d = 0.8 mm, a 3 mm pin, a thin
// layer that reaches its steady monolayer after ~3 mm of the 8 mm of sliding.
#include "engine/config/config_reader.hpp"
#include "engine/experiments/experiment.hpp"

namespace regocal::test {

inline json tiny_pin_on_disc_config() {
  return json::parse(R"({
    "experiment": "pin_on_disc",
    "seed": 3,
    "materials": {
      "lhs1": {"density_kg_m3": 1300, "youngs_modulus_Pa": 3.5e8, "poisson_ratio": 0.25},
      "ptfe": {"density_kg_m3": 2100, "youngs_modulus_Pa": 1.2e9, "poisson_ratio": 0.4},
      "steel": {"density_kg_m3": 7950, "youngs_modulus_Pa": 2.0e11, "poisson_ratio": 0.3},
      "side_wall": {"density_kg_m3": 7950, "youngs_modulus_Pa": 2.0e11, "poisson_ratio": 0.3}
    },
    "pairs": {
      "lhs1-lhs1": {"restitution": 0.3, "sliding_friction": 0.1, "rolling_friction": 0.3},
      "lhs1-ptfe": {"restitution": 0.3, "sliding_friction": 0.5, "rolling_friction": 0.3},
      "lhs1-steel": {"restitution": 0.5, "sliding_friction": 0.5, "rolling_friction": 0.3},
      "lhs1-side_wall": {"restitution": 0.3, "sliding_friction": 0.0},
      "ptfe-steel": {"restitution": 0.3, "sliding_friction": 0.35}
    },
    "particles": {"material": "lhs1", "size_distribution": {"kind": "uniform", "min_radius_m": 0.00036, "max_radius_m": 0.00044}},
    "pin": {"material": "ptfe", "pressure_Pa": 2e5, "length_m": 0.003, "slice_width_diameters": 3,
            "front_height_diameters": 6, "dashpot_N_s_m": 100},
    "disc": {"material": "steel", "sliding_speed_m_s": 0.1},
    "cell": {"side_wall_material": "side_wall", "layer_thickness_diameters": 1.2, "packing_fraction": 0.5, "feed_length_diameters": 10},
    "wear": {"law": "shear_work", "volume_per_shear_work_m3_J": 1.3e-12, "acceleration_factor": 1e4, "apply_every_steps": 50},
    "settle": {"min_time_s": 0.005, "max_time_s": 0.08, "pin_speed_m_s": 0.002, "kinetic_energy_per_particle_J": 1e-10},
    "slide": {"distance_m": 0.008, "sample_interval_m": 0.0002, "steady_from_fraction": 0.5},
    "lab": {"simulant": "LHS-1", "source": "dissertation Table 4.1", "run_distances_m": [12, 36, 90, 180],
            "measured_mass_change_g": {"R2": 0.011, "R6": 0.009, "R15": -0.002, "R30": -0.016}},
    "output": {"interval_s": 1.0}
  })");
}

// The tiny slice slid 4 mm with its face rigid (wear.deform_mesh false): the trajectory, and with
// it the work at the pin, does not depend on the wear coefficient.
inline json rigid_tiny_pin_on_disc_config() {
  json c = tiny_pin_on_disc_config();
  c["slide"]["distance_m"] = 0.004;
  c["wear"]["deform_mesh"] = false;
  return c;
}

// One run on one thread (the engine tests' results do not depend on it; one thread keeps ctest -j2 fair).
inline json run_on_one_thread(const json& config) {
  RunContext ctx;
  ctx.threads = 1;
  return run_experiment(config, ctx);
}

}  // namespace regocal::test
