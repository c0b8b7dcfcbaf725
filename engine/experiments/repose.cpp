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
// Fidelity levels share the geometry and differ in particle size (so in particle count), chosen
// from the measured noise/cost table of docs/repose.md (engine 0.3.0, 8 seeds per cell):
//   quick     d = 1.6 mm, ~2,800 inserted (D/d 12.5): one seed's sd 1.2 (h/r), 1.5 (cone) deg;
//   standard  d = 1.0 mm, ~11,000 inserted (D/d 20): sd 0.8 (h/r), 0.45 (bottom), 0.34 (cone) deg.
// Below D/d ~ 10 a single apex grain moves h/r by several degrees (d = 3 mm: sd 2.7 deg, and the
// slope bands are not readable); the shipped jobs add seeds (config "replicates") on top.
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

// Stage timing (named, with the reason):
// The loose column is inserted at rest, so the kinetic-energy criterion would hold at once: it is
// first tested when the top layer has fallen to the floor (free fall from the insertion top) plus
// this margin, in which the first landing impacts run through the column.
constexpr double kFillLandingMargin_s = 0.05;
// The rim's clearance above the heap is tested every 2 ms: at the fastest lab lift (0.1 m/s,
// Table 3.12) the rim rises 0.2 mm in that time, 10-15 % of the default clearance of 2 radii, so
// the lift ends within that of the clearance asked for.
constexpr double kLiftCheckInterval_s = 0.002;
// The rest stage runs at least 50 ms (2.5 times a grain's free fall over one 2 mm diameter) before
// its criterion is tested, so a heap the rim has only just cleared always has time to relax.
constexpr double kRestMinTime_s = 0.05;
// After the lift the tube is parked this many times (tube height + heap top) above the plate, out
// of reach of any grain bouncing up during rest (a wall cannot be removed from a System).
constexpr double kTubeParkFactor = 100.0;

double round_to(double v, double q) { return std::round(v / q) * q; }

double heap_top_m(const Particles& p) {
  double top = -1e300;
  for (std::size_t i = 0; i < p.size(); ++i) top = std::max(top, p.position_m[i].z + p.radius_m[i]);
  return top;
}

// One repose run: the system with its plate and tube, and what the stages measured on the way.
struct ReposeRun {
  ReposeRun(const MaterialTable& materials, const SystemSettings& settings) : sys(materials, settings) {}
  System sys;
  int tube = 0;
  double insert_top_m = 0;  // top of the loose insertion region (the tube is that tall while filling)
  std::size_t lost = 0;     // particles that left the plate (removed)
  std::vector<StageReport> reports;
  std::size_t struck = 0, column_particles = 0;  // fill: struck off at the levelling, left in the column
  double column_top_m = 0, column_solid_m3 = 0;
  double lift_height_m = 0;  // rim height where the lift ended
};

// Particles whose centre has gone below the plate surface have left the plate (it is finite).
void remove_lost(ReposeRun& r) {
  const Particles& p = r.sys.particles();
  bool any = false;
  for (std::size_t i = 0; i < p.size() && !any; ++i) any = p.position_m[i].z < 0.0;
  if (any) r.lost += r.sys.remove_particles_if([&](std::size_t i) { return r.sys.particles().position_m[i].z < 0.0; });
}

// Setup: the plate, the loose particles in the tube's region up to the height that holds them at
// insert_packing_fraction, and the tube, that tall while filling.
void set_up(const ReposeConfig& c, ReposeRun& r) {
  System& sys = r.sys;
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

  // Loose insertion region: the tube's radius (less one largest radius).
  const double r_in = R - r_max;
  const double solid = count * 4.0 / 3.0 * M_PI * c.setup.particles.sizes.mean_cubed_radius_m3();
  r.insert_top_m = std::max(c.fill_height_m, solid / (c.insert_packing_fraction * M_PI * r_in * r_in)) + r_max;
  insert_particles(sys.particles(), InsertionRegion::cylinder(0, 0, r_in, r_max, r.insert_top_m), count,
                   c.setup.particles.sizes, c.setup.particles.material, c.setup.particles.density_kg_m3, c.setup.seed,
                   "particles.count");
  CylinderWall tube;
  tube.name = "cylinder";
  tube.material = c.cylinder_material;
  tube.base_center_m = {0, 0, 0};
  tube.radius_m = R;
  tube.height_m = r.insert_top_m + 2 * r_max;
  r.tube = sys.add_cylinder(tube);
  sys.validate_pairs();
}

// Fill: settle under gravity, then strike off at fill height (the lab levels the top) and cut the
// tube to its real height.
void fill(const ReposeConfig& c, const RunContext& ctx, ReposeRun& r) {
  System& sys = r.sys;
  // Downward gravity only (read() refuses any other): the free-fall time of the top layer.
  const double fall_s = std::sqrt(2 * r.insert_top_m / -c.setup.settings.gravity_m_s2.z);
  StageSpec spec = settling_stage("fill", fall_s + kFillLandingMargin_s, c.fill_max_time_s, c.fill_ke_J,
                                  [&sys] { return kinetic_energy_per_particle_J(sys); }, 0.0, 0.25);
  spec.every_step = [&r] { remove_lost(r); };
  r.reports.push_back(run_stage(sys, spec, ctx, c.setup.output.interval_s));
  r.struck = sys.remove_particles_if([&](std::size_t i) {
    return sys.particles().position_m[i].z > c.fill_height_m - sys.particles().radius_m[i];
  });
  r.column_top_m = heap_top_m(sys.particles());
  r.column_particles = sys.particles().size();
  r.column_solid_m3 = 0;
  for (std::size_t i = 0; i < r.column_particles; ++i)
    r.column_solid_m3 += 4.0 / 3.0 * M_PI * std::pow(sys.particles().radius_m[i], 3);
  sys.cylinder(r.tube).height_m = c.cylinder_height_m;
}

// Lift: the tube rises at lift speed until its rim clears the heap top by lift.clearance_m (else
// the run stops), then is parked out of reach.
void lift(const ReposeConfig& c, const RunContext& ctx, ReposeRun& r) {
  System& sys = r.sys;
  const int tube = r.tube;
  // Criterion: the rim's clearance above the heap top (done when it exceeds lift.clearance_m).
  auto clearance = [&sys, tube] { return sys.cylinder(tube).base_center_m.z - heap_top_m(sys.particles()); };
  StageSpec spec = until_stage("lift", c.lift_max_time_s, [&] { return clearance() > c.lift_clearance_m; },
                               kLiftCheckInterval_s, 0.25, 0.75);
  spec.every_step = [&r] { remove_lost(r); };
  sys.cylinder(tube).velocity_m_s = {0, 0, c.lift_speed_m_s};
  StageReport report = run_stage(sys, spec, ctx, c.setup.output.interval_s);
  report.criterion_value = clearance();
  report.criterion_threshold = c.lift_clearance_m;
  r.reports.push_back(report);
  CylinderWall& cw = sys.cylinder(tube);
  cw.velocity_m_s = {0, 0, 0};
  r.lift_height_m = cw.base_center_m.z;
  if (!report.criterion_met) {
    throw SimulationError("lift: the cylinder did not clear the heap within lift.max_time_s = " +
                          std::to_string(c.lift_max_time_s) + " s (clearance " + std::to_string(clearance()) + " m)");
  }
  cw.base_center_m.z += kTubeParkFactor * (c.cylinder_height_m + heap_top_m(sys.particles()));
}

// Rest: the heap relaxes until the kinetic-energy criterion holds again.
void rest(const ReposeConfig& c, const RunContext& ctx, ReposeRun& r) {
  System& sys = r.sys;
  StageSpec spec = settling_stage("rest", kRestMinTime_s, c.rest_max_time_s, c.rest_ke_J,
                                  [&sys] { return kinetic_energy_per_particle_J(sys); }, 0.75, 1.0);
  spec.every_step = [&r] { remove_lost(r); };
  r.reports.push_back(run_stage(sys, spec, ctx, c.setup.output.interval_s));
  remove_lost(r);
}

HeapParticles heap_of(const Particles& p) {
  HeapParticles heap;
  for (std::size_t i = 0; i < p.size(); ++i) {
    heap.x_m.push_back(p.position_m[i].x);
    heap.y_m.push_back(p.position_m[i].y);
    heap.z_m.push_back(p.position_m[i].z);
    heap.radius_m.push_back(p.radius_m[i]);
  }
  return heap;
}

// Result: the read-out of the heap, the counts and heights of every stage, and the final heap.
json result_json(const ReposeConfig& c, const ReposeRun& r, const HeapParticles& heap, const ReposeReadout& ro) {
  const Particles& p = r.sys.particles();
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
  result["particles"] = p.size();
  result["particles_inserted"] = c.setup.particles.count;
  result["particles_struck_off"] = r.struck;
  result["particles_in_column"] = r.column_particles;
  result["particles_kept"] = p.size();
  result["particles_lost"] = r.lost;
  result["column_top_m"] = r.column_top_m;
  // Solid fraction of the levelled column (wall layer included), below its top grain.
  result["column_packing_fraction"] = r.column_solid_m3 / (M_PI * R * R * r.column_top_m);
  // The poured column's bulk density: what the lab's 1.30 / 1.56 g/cm^3 (Tables 3.3, 3.4) measure.
  result["column_bulk_density_kg_m3"] = result["column_packing_fraction"].get<double>() * c.setup.particles.density_kg_m3;
  result["lift_height_m"] = r.lift_height_m;
  json stages = json::array();
  for (const auto& s : r.reports) stages.push_back(s.to_json());
  result["stages"] = stages;
  result["steps"] = r.sys.step_count();
  result["simulated_s"] = r.sys.time_s();
  result["time_step_s"] = r.sys.settings().time_step_s;
  result["rayleigh_time_step_s"] = c.setup.rayleigh_step_s;
  result["kinetic_energy_per_particle_J"] = kinetic_energy_per_particle_J(r.sys);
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

void write_files(const ReposeConfig& c, const ReposeRun& r, const HeapParticles& heap, const ReposeReadout& ro,
                 const std::string& dir) {
  write_heap_profile_csv(dir + "/heap_profile.csv", ro);
  write_heap_svg(dir + "/heap_profile.svg", heap, ro);
  const Particles& p = r.sys.particles();
  if (c.setup.output.csv) write_particles_csv(dir + "/particles.csv", p);
  if (c.setup.output.vtk) {
    write_particles_vtk(dir + "/particles.vtk", p);
    std::vector<CylinderWall> cylinders = r.sys.cylinders();
    cylinders[r.tube].base_center_m.z = r.lift_height_m;  // drawn where the lift ended
    write_walls_vtk(dir + "/walls.vtk", r.sys.planes(), cylinders, c.plate_radius_m);
  }
}

json run(const json& resolved, const RunContext& ctx) {
  ReposeConfig c = read(resolved, nullptr);
  SystemSettings settings = c.setup.settings;
  settings.threads = ctx.threads;
  ReposeRun r(c.setup.materials, settings);
  set_up(c, r);
  fill(c, ctx, r);
  lift(c, ctx, r);
  rest(c, ctx, r);
  const HeapParticles heap = heap_of(r.sys.particles());
  const ReposeReadout ro = read_repose_angles(heap, c.readout);
  json result = result_json(c, r, heap, ro);
  if (!ctx.output_dir.empty()) write_files(c, r, heap, ro, ctx.output_dir);
  return result;
}

// The column's count (set in read from the geometry) over the three stages at their caps.
RunCost cost(const json& resolved) {
  const ReposeConfig c = read(resolved, nullptr);
  RunCost k{c.setup.particles.count, "particles.count", c.setup.settings.time_step_s, 0.0, ""};
  double longest = -1;
  for (const auto& [field, t] : {std::pair<const char*, double>{"fill.max_time_s", c.fill_max_time_s},
                                 {"lift.max_time_s", c.lift_max_time_s}, {"rest.max_time_s", c.rest_max_time_s}}) {
    k.max_simulated_s += t;
    if (t > longest) {
      longest = t;
      k.longest_stage_field = field;
    }
  }
  return k;
}

}  // namespace

const Experiment& repose_experiment() {
  static const Experiment e{"repose", "cylinder-lift angle of repose on a finite plate (seed 4.4.1-4.4.2)", resolve_by_reading<read>,
                            run, cost};
  return e;
}

}  // namespace regocal
