// Experiment `repose`: the cylinder-lift angle-of-repose test (seed 3.2.2, 4.4.1-4.4.2).
//
// A tube (lab: 20 mm inner diameter x 30 mm high) stands on a finite plate. Stages:
//  fill  particles are inserted loosely into a taller tube region (random addition jams near a
//        packing of 0.3, so a full 30 mm column needs ~2.5x its height of loose particles), settle
//        under gravity until the kinetic energy per particle is below a threshold, and every
//        particle whose centre is above fill_height - r is struck off (the lab fills "to its full
//        height" and levels the top);
//  lift  the tube rises at a constant speed (lab range 0.008-0.1 m/s, Table 3.12) until its bottom
//        rim clears the heap's top; the column collapses through the rising gap into a heap;
//  rest  the tube is gone; the heap relaxes until the kinetic energy criterion holds again.
// Particles that leave the plate (centre below its surface) are removed and counted throughout.
// The seed's model: frictionless steel tube, restitution 0.3; plate friction 0.5, restitution 0.5
// (4.4.2). The heap is read with every operator of engine/readout/repose_angle.hpp.
//
// Fidelity levels share the geometry and differ in particle size (so in particle count):
//   quick     d = 2.0 mm, ~1,300 particles in the full tube (the LIGGGHTS cross-check deck's size);
//   standard  d = 1.3 mm, ~4,700 particles.
// Any field given explicitly overrides the fidelity's default (a size_distribution replaces the
// default one as a whole).
#include <algorithm>
#include <cmath>

#include "engine/experiments/experiment.hpp"
#include "engine/experiments/stage_runner.hpp"
#include "engine/io/particle_output.hpp"
#include "engine/particles/insertion.hpp"
#include "engine/readout/heap_output.hpp"
#include "engine/readout/repose_angle.hpp"
#include "engine/system/simulation_setup.hpp"

namespace regocal {

namespace {

struct ReposeConfig {
  SimulationSetup setup;
  std::string fidelity;
  double cylinder_radius_m = 0, cylinder_height_m = 0, fill_height_m = 0;
  int cylinder_material = 0, plate_material = 0;
  double plate_radius_m = 0;
  double fill_packing_fraction = 0;  // solid fraction assumed for the settled column (sets the count)
  double insert_packing_fraction = 0;  // of the loose insertion region
  double fill_max_time_s = 0, fill_ke_J = 0;
  double lift_speed_m_s = 0, lift_max_time_s = 0, lift_clearance_m = 0;
  double rest_max_time_s = 0, rest_ke_J = 0;
  ReposeReadoutOptions readout;
};

// Fidelity defaults; the kinetic-energy thresholds scale with particle mass (r^3) so that "settled"
// means the same rms speed (~1.5 cm/s at the threshold for 2 mm grains) at both sizes.
json fidelity_defaults(const std::string& fidelity) {
  const double r = fidelity == "standard" ? 0.65e-3 : 1.0e-3;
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

ReposeConfig read(const json& input, json* resolved) {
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

double round_to(double v, double q) { return std::round(v / q) * q; }

double heap_top_m(const Particles& p) {
  double top = -1e300;
  for (std::size_t i = 0; i < p.size(); ++i) top = std::max(top, p.position_m[i].z + p.radius_m[i]);
  return top;
}

json run(const json& resolved, const RunContext& ctx) {
  ReposeConfig c = read(resolved, nullptr);
  SystemSettings settings = c.setup.settings;
  settings.threads = ctx.threads;
  System sys(c.setup.materials, settings);
  const double R = c.cylinder_radius_m;
  const double r_max = c.setup.particles.sizes.max_radius_m();
  const long count = c.setup.particles.count;

  PlaneWall plate;
  plate.name = "plate";
  plate.material = c.plate_material;
  plate.point_m = {0, 0, 0};
  plate.normal = {0, 0, 1};
  plate.extent_radius_m = c.plate_radius_m;
  plate.measure_force = true;
  sys.add_plane(plate);

  // Loose insertion region: the tube's radius (less one largest radius) up to the height that
  // holds the particles at insert_packing_fraction. The tube is that tall while filling.
  const double r_in = R - r_max;
  const double solid = count * 4.0 / 3.0 * M_PI * c.setup.particles.sizes.mean_cubed_radius_m3();
  const double z_top = std::max(c.fill_height_m, solid / (c.insert_packing_fraction * M_PI * r_in * r_in)) + r_max;
  insert_particles(sys.particles(), InsertionRegion::cylinder(0, 0, r_in, r_max, z_top), count, c.setup.particles.sizes,
                   c.setup.particles.material, c.setup.particles.density_kg_m3, c.setup.seed, "particles.count");
  CylinderWall tube;
  tube.name = "cylinder";
  tube.material = c.cylinder_material;
  tube.base_center_m = {0, 0, 0};
  tube.radius_m = R;
  tube.height_m = z_top + 2 * r_max;
  const int tube_index = sys.add_cylinder(tube);
  sys.validate_pairs();

  // Particles whose centre has gone below the plate surface have left the plate (it is finite).
  std::size_t lost = 0;
  auto remove_lost = [&] {
    const Particles& p = sys.particles();
    bool any = false;
    for (std::size_t i = 0; i < p.size() && !any; ++i) any = p.position_m[i].z < 0.0;
    if (any) lost += sys.remove_particles_if([&](std::size_t i) { return sys.particles().position_m[i].z < 0.0; });
  };
  auto ke = [&] { return kinetic_energy_per_particle_J(sys); };

  std::vector<StageReport> reports;
  StageSpec fill;
  fill.name = "fill";
  fill.min_time_s = std::sqrt(2 * z_top / 9.81) + 0.05;  // at least the free-fall time of the top layer
  fill.max_time_s = c.fill_max_time_s;
  fill.threshold = c.fill_ke_J;
  fill.value = ke;
  fill.every_step = remove_lost;
  fill.progress_begin = 0.0;
  fill.progress_end = 0.25;
  reports.push_back(run_stage(sys, fill, ctx, c.setup.output.interval_s));
  // Strike off: the column is levelled at fill height.
  const std::size_t struck = sys.remove_particles_if([&](std::size_t i) {
    return sys.particles().position_m[i].z > c.fill_height_m - sys.particles().radius_m[i];
  });
  const double column_top = heap_top_m(sys.particles());
  const std::size_t column_particles = sys.particles().size();
  double column_solid_m3 = 0;
  for (std::size_t i = 0; i < column_particles; ++i) column_solid_m3 += 4.0 / 3.0 * M_PI * std::pow(sys.particles().radius_m[i], 3);
  sys.cylinder(tube_index).height_m = c.cylinder_height_m;

  StageSpec lift;
  lift.name = "lift";
  lift.max_time_s = c.lift_max_time_s;
  lift.check_every_s = 0.002;
  // Criterion: the rim's clearance above the heap top (done when it exceeds lift.clearance_m).
  auto clearance = [&] { return sys.cylinder(tube_index).base_center_m.z - heap_top_m(sys.particles()); };
  lift.done = [&] { return clearance() > c.lift_clearance_m; };
  lift.every_step = remove_lost;
  lift.progress_begin = 0.25;
  lift.progress_end = 0.75;
  sys.cylinder(tube_index).velocity_m_s = {0, 0, c.lift_speed_m_s};
  StageReport lift_report = run_stage(sys, lift, ctx, c.setup.output.interval_s);
  lift_report.criterion_value = clearance();
  lift_report.criterion_threshold = c.lift_clearance_m;
  reports.push_back(lift_report);
  CylinderWall& cw = sys.cylinder(tube_index);
  cw.velocity_m_s = {0, 0, 0};
  const double lift_height = cw.base_center_m.z;
  if (!lift_report.criterion_met) {
    throw SimulationError("lift: the cylinder did not clear the heap within lift.max_time_s = " +
                          std::to_string(c.lift_max_time_s) + " s (clearance " + std::to_string(clearance()) + " m)");
  }
  // The tube is taken away (parked far above) so it cannot touch a grain bouncing up during rest.
  cw.base_center_m.z += 100.0 * (c.cylinder_height_m + heap_top_m(sys.particles()));

  StageSpec rest;
  rest.name = "rest";
  rest.min_time_s = 0.05;
  rest.max_time_s = c.rest_max_time_s;
  rest.threshold = c.rest_ke_J;
  rest.value = ke;
  rest.every_step = remove_lost;
  rest.progress_begin = 0.75;
  rest.progress_end = 1.0;
  reports.push_back(run_stage(sys, rest, ctx, c.setup.output.interval_s));
  remove_lost();

  const Particles& p = sys.particles();
  HeapParticles heap;
  for (std::size_t i = 0; i < p.size(); ++i) {
    heap.x_m.push_back(p.position_m[i].x);
    heap.y_m.push_back(p.position_m[i].y);
    heap.z_m.push_back(p.position_m[i].z);
    heap.radius_m.push_back(p.radius_m[i]);
  }
  ReposeReadout ro = read_repose_angles(heap, c.readout);
  json ro_json = to_json(ro);

  json result;
  result["fidelity"] = c.fidelity;
  result["readout"] = ro_json;
  result["angles_deg"] = ro_json.value("angles_deg", json::object());
  result["valid"] = ro.valid;
  if (!ro.valid) result["invalid_reason"] = ro.reason;
  result["heap_height_m"] = ro.heap_height_m;
  result["base_radius_m"] = ro.base_radius_m;
  result["particles"] = p.size();
  result["particles_inserted"] = count;
  result["particles_struck_off"] = struck;
  result["particles_in_column"] = column_particles;
  result["particles_kept"] = p.size();
  result["particles_lost"] = lost;
  result["column_top_m"] = column_top;
  // Solid fraction of the levelled column (wall layer included), below its top grain.
  result["column_packing_fraction"] = column_solid_m3 / (M_PI * R * R * column_top);
  result["lift_height_m"] = lift_height;
  json stages = json::array();
  for (const auto& r : reports) stages.push_back(r.to_json());
  result["stages"] = stages;
  result["steps"] = sys.step_count();
  result["simulated_s"] = sys.time_s();
  result["time_step_s"] = settings.time_step_s;
  result["rayleigh_time_step_s"] = c.setup.rayleigh_step_s;
  result["kinetic_energy_per_particle_J"] = kinetic_energy_per_particle_J(sys);
  // Final heap, compact: re-reading it with another operator needs no new DEM run.
  json hx = json::array(), hy = json::array(), hz = json::array(), hr = json::array();
  for (std::size_t i = 0; i < heap.size(); ++i) {
    hx.push_back(round_to(heap.x_m[i], 1e-7));
    hy.push_back(round_to(heap.y_m[i], 1e-7));
    hz.push_back(round_to(heap.z_m[i], 1e-7));
    hr.push_back(round_to(heap.radius_m[i], 1e-7));
  }
  result["heap"] = {{"x_m", hx}, {"y_m", hy}, {"z_m", hz}, {"radius_m", hr}};

  if (!ctx.output_dir.empty()) {
    write_heap_profile_csv(ctx.output_dir + "/heap_profile.csv", ro);
    write_heap_svg(ctx.output_dir + "/heap_profile.svg", heap, ro);
    if (c.setup.output.csv) write_particles_csv(ctx.output_dir + "/particles.csv", p);
    if (c.setup.output.vtk) {
      write_particles_vtk(ctx.output_dir + "/particles.vtk", p);
      std::vector<CylinderWall> cylinders = sys.cylinders();
      cylinders[tube_index].base_center_m.z = lift_height;  // drawn where the lift ended
      write_walls_vtk(ctx.output_dir + "/walls.vtk", sys.planes(), cylinders, c.plate_radius_m);
    }
  }
  return result;
}

}  // namespace

const Experiment& repose_experiment() {
  static const Experiment e{"repose", "cylinder-lift angle of repose on a finite plate (seed 4.4.1-4.4.2)", resolve_by_reading<read>,
                            run};
  return e;
}

}  // namespace regocal
