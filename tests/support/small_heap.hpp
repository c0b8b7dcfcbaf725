#pragma once
// The tests' small heap: the shipped quick repose config with 2 mm grains in a 14 mm x 14 mm tube
// on a 35 mm plate, poured and rested at 1e-9 J per grain (~100 grains, a second of one core). The
// tests' cost and tolerances assume these sizes, whatever the quick fidelity's own are.
#include <string>

#include "engine/config/config_reader.hpp"

namespace regocal::test {

inline json small_heap_config() {
  json c = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/repose_quick.json");
  c["particles"]["size_distribution"] = {{"kind", "monodisperse"}, {"radius_m", 0.001}};
  c["fill"]["kinetic_energy_per_particle_J"] = 1e-9;
  c["rest"]["kinetic_energy_per_particle_J"] = 1e-9;
  c["cylinder"]["inner_diameter_m"] = 0.014;
  c["cylinder"]["height_m"] = 0.014;
  c["plate"]["radius_m"] = 0.035;
  return c;
}

}  // namespace regocal::test
