// Config of experiment `pin_on_disc` (docs/pin_on_disc.md lists every field with its source).
#include <limits>
#include <cmath>
#include <string>

#include "engine/experiments/pin_on_disc_parts.hpp"

namespace regocal::pin_on_disc {

PinOnDiscConfig read(const json& config, json* resolved) {
  FieldReader root(config, "", resolved);
  root.text("experiment");
  PinOnDiscConfig c;
  // particles.count is derived from the layer (cell.*), so a given count would be ignored: refuse it.
  if (config.contains("particles") && config["particles"].is_object() && config["particles"].contains("count"))
    throw ConfigError("particles.count", "is derived from cell.layer_thickness_diameters for pin_on_disc; remove it");
  c.setup = read_simulation_setup(root, 1);
  if (resolved && resolved->contains("particles")) (*resolved)["particles"].erase("count");
  const MaterialTable& mt = c.setup.materials;

  FieldReader pin = root.object("pin");
  c.pin_material = mt.index(pin.text("material"), pin.path_of("material"));
  // Lab: 0.2 MPa (Table 3.5). Below 1 kPa gravity dominates the layer, above 10 MPa PTFE yields.
  c.pressure_Pa = pin.number("pressure_Pa", closed(1e3, 1e7), 2e5);
  c.length_m = pin.number("length_m", closed(1e-3, 0.05), 0.008);
  c.full_width_m = pin.number("full_width_m", closed(1e-3, 0.05), 0.008);
  c.height_m = pin.number("height_m", closed(1e-3, 0.05), 0.008);
  c.slice_width_diameters = pin.number("slice_width_diameters", closed(2.0, 200.0), 4.0);
  c.front_height_diameters = pin.number("front_height_diameters", closed(2.0, 200.0), 10.0);
  c.triangle_size_diameters = pin.number("triangle_size_diameters", closed(0.2, 5.0), 1.0);
  // Angle of the leading face to the disc: 90 = square edge (the lab pin); a chamfer is meant to
  // drag simulant into a converging gap (docs/pin_on_disc.md: not yet stable, a particle got
  // through the chamfer edge in the one run tried).
  c.lead_angle_deg = pin.number("leading_face_angle_deg", closed(15.0, 90.0), 90.0);
  c.dashpot_N_s_m = pin.number("dashpot_N_s_m", closed(0.0, 1e6), 100.0);
  c.mass_kg = pin.number("mass_kg", closed(0.0, 100.0), 0.0);
  pin.finish();

  FieldReader disc = root.object("disc");
  c.disc_material = mt.index(disc.text("material"), disc.path_of("material"));
  c.sliding_speed_m_s = disc.number("sliding_speed_m_s", positive(10.0), 0.1);
  disc.finish();

  FieldReader cell = root.object("cell");
  c.side_wall_material = mt.index(cell.text("side_wall_material"), cell.path_of("side_wall_material"));
  c.layer_thickness_diameters = cell.number("layer_thickness_diameters", closed(1.0, 50.0), 4.0);
  c.feed_length_diameters = cell.number("feed_length_diameters", closed(2.0, 200.0), 8.0);
  c.packing_fraction = cell.number("packing_fraction", closed(0.3, 0.74), 0.6);
  cell.finish();

  FieldReader wear = root.object("wear");
  c.wear_physical = read_wear_model(wear);
  c.acceleration = wear.number("acceleration_factor", closed(1.0, 1e9), 1.0);
  c.apply_every_steps = wear.integer("apply_every_steps", 1, 10000000, 100);
  c.deform_mesh = wear.boolean("deform_mesh", true);
  wear.finish();

  FieldReader settle = root.object_or_empty("settle");
  c.settle_min_s = settle.number("min_time_s", closed(0.0, 10.0), 0.01);
  c.settle_max_s = settle.number("max_time_s", positive(10.0), 0.2);
  c.settle_pin_speed_m_s = settle.number("pin_speed_m_s", positive(1.0), 2e-3);
  c.settle_ke_J = settle.number("kinetic_energy_per_particle_J", positive(1.0), 1e-11);
  settle.finish();

  FieldReader slide = root.object_or_empty("slide");
  c.slide_distance_m = slide.number("distance_m", positive(10.0), 0.01);
  c.sample_interval_m = slide.number("sample_interval_m", positive(c.slide_distance_m), c.slide_distance_m / 40);
  c.steady_from_fraction = slide.number("steady_from_fraction", closed(0.0, 0.9), 0.5);
  c.max_cof_drift = slide.number("max_cof_drift", positive(10.0), 0.1);
  c.max_depth_over_radius = slide.number("max_depth_over_radius", positive(1.0), 0.05);
  c.recirculate_every_steps = slide.integer("recirculate_every_steps", 1, 1000000, 50);
  // The steady-state read-outs need >= 4 samples beyond steady_from_fraction: refuse such a config
  // before simulating, not after (the run checks the exact count again at the end).
  const double steady_samples = (1.0 - c.steady_from_fraction) * c.slide_distance_m / c.sample_interval_m;
  if (steady_samples < 4.0)
    slide.fail("sample_interval_m", "gives " + std::to_string(steady_samples) +
                                        " samples in the steady part (need >= 4): use at most (1 - steady_from_fraction) "
                                        "x distance_m / 4 = " +
                                        std::to_string((1.0 - c.steady_from_fraction) * c.slide_distance_m / 4.0) + " m");
  slide.finish();

  FieldReader lab = root.object("lab");
  c.simulant = lab.text("simulant");
  c.lab_source = lab.text("source");
  c.run_distances_m = lab.numbers("run_distances_m", positive(1e6), 4, 4);
  FieldReader measured = lab.object("measured_mass_change_g");
  // null = not measured (a simulant sheet without that run): echoed as null, never compared.
  for (int k = 0; k < 4; ++k) {
    const bool absent = measured.has(kRunLabels[k]) && measured.raw(kRunLabels[k]).is_null();
    c.measured_g[k] = absent ? std::numeric_limits<double>::quiet_NaN() : measured.number(kRunLabels[k], closed(-100.0, 100.0));
  }
  measured.finish();
  lab.finish();
  root.finish();
  return c;
}

}  // namespace regocal::pin_on_disc
