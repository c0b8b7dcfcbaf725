#include "engine/experiments/repose_config.hpp"

#include <algorithm>
#include <cmath>

namespace regocal {

namespace {

// Fidelity defaults; the kinetic-energy thresholds scale with particle mass (r^3) so that "settled"
// means the same rms speed (~1.5 cm/s at the threshold for 2 mm grains) at both sizes.
json fidelity_defaults(const std::string& fidelity) {
  const double r = fidelity == "standard" ? 0.5e-3 : 0.8e-3;
  const double ke = 1e-9 * std::pow(r / 1e-3, 3);
  return {{"particles", {{"size_distribution", {{"kind", "monodisperse"}, {"radius_m", r}}}}},
          {"fill", {{"kinetic_energy_per_particle_J", ke}}},
          {"rest", {{"kinetic_energy_per_particle_J", ke}}}};
}

// Copies every default the config does not give; size_distribution is replaced, not merged.
void fill_missing(json& config, const json& defaults) {
  for (auto it = defaults.begin(); it != defaults.end(); ++it) {
    auto found = config.find(it.key());
    if (found == config.end()) {
      config[it.key()] = it.value();
    } else if (found->is_object() && it.value().is_object() && it.key() != "size_distribution") {
      fill_missing(*found, it.value());
    }
  }
}

double round_to(double v, double q) { return std::round(v / q) * q; }

}  // namespace

ReposeConfig read_repose_config(const json& input, json* resolved) {
  if (!input.is_object()) throw ConfigError("", "config must be a JSON object");
  json config = input;
  {
    FieldReader probe(config, "", nullptr);
    const std::string fidelity = probe.text("fidelity", {"quick", "standard"}, "quick");
    fill_missing(config, fidelity_defaults(fidelity));
  }
  FieldReader root(config, "", resolved);
  root.text("experiment");
  ReposeConfig c;
  c.fidelity = root.text("fidelity", {"quick", "standard"}, "quick");

  FieldReader cyl = root.object_or_empty("cylinder");
  c.cylinder_radius_m = 0.5 * cyl.number("inner_diameter_m", closed(2e-3, 1.0), 0.020);
  c.cylinder_height_m = cyl.number("height_m", closed(2e-3, 2.0), 0.030);
  c.fill_height_m = cyl.number("fill_height_m", closed(1e-3, c.cylinder_height_m), c.cylinder_height_m);
  const std::string cyl_material = cyl.text("material");
  FieldReader plate = root.object_or_empty("plate");
  const std::string plate_material = plate.text("material");
  c.plate_radius_m = plate.number("radius_m", closed(c.cylinder_radius_m, 10.0), 0.050);

  FieldReader fill = root.object_or_empty("fill");
  c.fill_packing_fraction = fill.number("packing_fraction", closed(0.3, 0.74), 0.64);
  c.insert_packing_fraction = fill.number("insert_packing_fraction", closed(0.05, 0.3), 0.25);
  c.fill_max_time_s = fill.number("max_time_s", positive(100.0), 2.0);
  c.fill_ke_J = fill.number("kinetic_energy_per_particle_J", positive(1.0));
  FieldReader lift = root.object_or_empty("lift");
  c.lift_speed_m_s = lift.number("speed_m_s", closed(1e-4, 10.0), 0.01);
  FieldReader rest = root.object_or_empty("rest");
  c.rest_max_time_s = rest.number("max_time_s", positive(100.0), 2.0);
  c.rest_ke_J = rest.number("kinetic_energy_per_particle_J", positive(1.0));
  rest.finish();

  // The particle count follows from the column: packing_fraction x tube volume up to fill height
  // over the mean particle volume (excess is struck off after settling). Read the size
  // distribution once without recording to know that volume, then read for real.
  {
    json scratch = config;
    if (scratch.contains("particles") && scratch["particles"].is_object()) scratch["particles"].erase("count");
    FieldReader probe(scratch, "", nullptr);
    SimulationSetup s = read_simulation_setup(probe, 1);
    const double v_column = M_PI * c.cylinder_radius_m * c.cylinder_radius_m * c.fill_height_m;
    const double v_particle = 4.0 / 3.0 * M_PI * s.particles.sizes.mean_cubed_radius_m3();
    c.setup = read_simulation_setup(root, std::max(1L, std::lround(c.fill_packing_fraction * v_column / v_particle)));
  }
  // The heap forms on a horizontal plate and the fill's free-fall time is along z: gravity must
  // point down (a config may set another magnitude, e.g. the Moon's 1.62 m/s^2).
  if (!(c.setup.settings.gravity_m_s2.z < 0)) {
    root.fail("gravity_m_s2", "must point down (z < 0) for the repose test, whose heap forms on a horizontal plate");
  }
  c.cylinder_material = c.setup.materials.index(cyl_material, cyl.path_of("material"));
  c.plate_material = c.setup.materials.index(plate_material, plate.path_of("material"));
  // Every pair that meets in the run must have a law (the error names pairs.a-b).
  const int particle = c.setup.particles.material;
  c.setup.materials.require_pair(particle, particle);
  c.setup.materials.require_pair(particle, c.cylinder_material);
  c.setup.materials.require_pair(particle, c.plate_material);
  cyl.finish();
  plate.finish();
  fill.finish();
  const double r_max = c.setup.particles.sizes.max_radius_m();
  if (c.cylinder_radius_m < 3 * r_max) {
    cyl.fail("inner_diameter_m", "must be at least 6 particle radii (the largest radius is " + std::to_string(r_max) + " m)");
  }
  // The lift ends when the rim clears the heap top; without that within max_time the run stops.
  c.lift_clearance_m = lift.number("clearance_m", closed(0.0, 0.1), 2 * r_max);
  c.lift_max_time_s = lift.number("max_time_s", positive(1000.0), 3.0 * c.cylinder_height_m / c.lift_speed_m_s + 0.5);
  lift.finish();

  FieldReader ro = root.object_or_empty("readout");
  c.readout = read_repose_readout_options(ro);
  ro.finish();
  root.finish();
  return c;
}

double repose_insert_top_m(const ReposeConfig& c) {
  const double r_max = c.setup.particles.sizes.max_radius_m();
  const double r_in = c.cylinder_radius_m - r_max;
  const double solid = c.setup.particles.count * 4.0 / 3.0 * M_PI * c.setup.particles.sizes.mean_cubed_radius_m3();
  return std::max(c.fill_height_m, solid / (c.insert_packing_fraction * M_PI * r_in * r_in)) + r_max;
}

// Result: the read-out of the heap, the counts and heights of every stage, and the final heap.
json repose_result_json(const ReposeConfig& c, const ReposeMeasures& r, const HeapParticles& heap,
                        const ReposeReadout& ro) {
  const double R = c.cylinder_radius_m;
  json ro_json = to_json(ro);
  json result;
  result["fidelity"] = c.fidelity;
  result["readout"] = ro_json;
  result["angles_deg"] = ro_json.value("angles_deg", json::object());
  result["valid"] = ro.valid;
  if (!ro.valid) result["invalid_reason"] = ro.reason;
  result["heap_height_m"] = ro.heap_height_m;
  result["base_radius_m"] = ro.base_radius_m;
  result["particles"] = heap.size();
  result["particles_inserted"] = c.setup.particles.count;
  result["particles_struck_off"] = r.particles_struck;
  result["particles_in_column"] = r.column_particles;
  result["particles_kept"] = heap.size();
  result["particles_lost"] = r.particles_lost;
  result["column_top_m"] = r.column_top_m;
  // Solid fraction of the levelled column (wall layer included), below its top grain.
  result["column_packing_fraction"] = r.column_solid_m3 / (M_PI * R * R * r.column_top_m);
  // The poured column's bulk density: what the lab's 1.30 / 1.56 g/cm^3 (Tables 3.3, 3.4) measure.
  result["column_bulk_density_kg_m3"] = result["column_packing_fraction"].get<double>() * c.setup.particles.density_kg_m3;
  result["lift_height_m"] = r.lift_height_m;
  result["stages"] = r.stages;
  result["steps"] = r.steps;
  result["simulated_s"] = r.simulated_s;
  result["time_step_s"] = r.time_step_s;
  result["rayleigh_time_step_s"] = c.setup.rayleigh_step_s;
  result["kinetic_energy_per_particle_J"] = r.kinetic_energy_per_particle_J;
  // Final heap, compact: re-reading it with another operator needs no new DEM run.
  json hx = json::array(), hy = json::array(), hz = json::array(), hr = json::array();
  for (std::size_t i = 0; i < heap.size(); ++i) {
    hx.push_back(round_to(heap.x_m[i], 1e-7));
    hy.push_back(round_to(heap.y_m[i], 1e-7));
    hz.push_back(round_to(heap.z_m[i], 1e-7));
    hr.push_back(round_to(heap.radius_m[i], 1e-7));
  }
  result["heap"] = {{"x_m", hx}, {"y_m", hy}, {"z_m", hz}, {"radius_m", hr}};
  return result;
}

}  // namespace regocal
