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
#include "engine/experiments/repose_config.hpp"
#include "engine/experiments/stage_runner.hpp"
#include "engine/io/particle_output.hpp"
#include "engine/particles/insertion.hpp"
#include "engine/readout/heap_output.hpp"
#include "engine/readout/repose_angle.hpp"
#include "engine/system/simulation_setup.hpp"

namespace regocal {

namespace {

// Stage timing: kFillLandingMargin_s, kLiftCheckInterval_s, kRestMinTime_s (repose_config.hpp).
// After the lift the tube is parked this many times (tube height + heap top) above the plate, out
// of reach of any grain bouncing up during rest (a wall cannot be removed from a System).
constexpr double kTubeParkFactor = 100.0;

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
  r.insert_top_m = repose_insert_top_m(c);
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

// What the stages measured, for the result shared with the LIGGGHTS backend.
ReposeMeasures measures_of(const ReposeRun& r) {
  ReposeMeasures m;
  m.particles_struck = r.struck;
  m.column_particles = r.column_particles;
  m.particles_lost = r.lost;
  m.column_top_m = r.column_top_m;
  m.column_solid_m3 = r.column_solid_m3;
  m.lift_height_m = r.lift_height_m;
  for (const auto& s : r.reports) m.stages.push_back(s.to_json());
  m.steps = r.sys.step_count();
  m.simulated_s = r.sys.time_s();
  m.time_step_s = r.sys.settings().time_step_s;
  m.kinetic_energy_per_particle_J = kinetic_energy_per_particle_J(r.sys);
  return m;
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
  ReposeConfig c = read_repose_config(resolved, nullptr);
  SystemSettings settings = c.setup.settings;
  settings.threads = ctx.threads;
  ReposeRun r(c.setup.materials, settings);
  set_up(c, r);
  fill(c, ctx, r);
  lift(c, ctx, r);
  rest(c, ctx, r);
  const HeapParticles heap = heap_of(r.sys.particles());
  const ReposeReadout ro = read_repose_angles(heap, c.readout);
  json result = repose_result_json(c, measures_of(r), heap, ro);
  if (!ctx.output_dir.empty()) write_files(c, r, heap, ro, ctx.output_dir);
  return result;
}

// The column's count (set in read from the geometry) over the three stages at their caps.
RunCost cost(const json& resolved) {
  const ReposeConfig c = read_repose_config(resolved, nullptr);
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
  static const Experiment e{"repose", "cylinder-lift angle of repose on a finite plate (seed 4.4.1-4.4.2)", resolve_by_reading<read_repose_config>,
                            run, cost};
  return e;
}

}  // namespace regocal
