// Experiment `box_settle`: N particles inserted into a closed box settle under gravity onto its
// floor until the kinetic energy per particle falls below a threshold. The engine's smallest
// complete experiment: the main command before calibration exists, and the benchmark's workload.
#include <cmath>

#include "engine/experiments/experiment.hpp"
#include "engine/experiments/stage_runner.hpp"
#include "engine/io/particle_output.hpp"
#include "engine/particles/insertion.hpp"
#include "engine/system/simulation_setup.hpp"

namespace regocal {

namespace {

// The grains are inserted at rest, so the kinetic-energy criterion would hold at t = 0: it is first
// tested after 50 ms, when a grain has fallen 12 mm and moves at 0.5 m/s (a 1 mm grain then
// carries ~1.6e-7 J, 160 times the default threshold of 1e-9 J).
constexpr double kSettleMinTime_s = 0.05;

struct BoxSettleConfig {
  SimulationSetup setup;
  Vec3 size_m;
  int wall_material = 0;
  double fill_height_m = 0;
  double max_time_s = 0;
  double ke_threshold_J = 0;
};

BoxSettleConfig read(const json& config, json* resolved) {
  FieldReader root(config, "", resolved);
  root.text("experiment");
  BoxSettleConfig c{read_simulation_setup(root, 2000), {}, 0, 0, 0, 0};
  FieldReader box = root.object("box");
  c.size_m = box.vec3("size_m", closed(1e-4, 10.0));
  c.wall_material = c.setup.materials.index(box.text("wall_material"), box.path_of("wall_material"));
  c.fill_height_m = box.number("fill_height_m", closed(1e-4, c.size_m.z), c.size_m.z);
  box.finish();
  FieldReader settle = root.object_or_empty("settle");
  c.max_time_s = settle.number("max_time_s", positive(100.0), 1.0);
  c.ke_threshold_J = settle.number("kinetic_energy_per_particle_J", positive(1.0), 1e-9);
  settle.finish();
  root.finish();
  return c;
}

json run(const json& resolved, const RunContext& ctx) {
  BoxSettleConfig c = read(resolved, nullptr);
  SystemSettings settings = c.setup.settings;
  settings.threads = ctx.threads;
  System sys(c.setup.materials, settings);
  const Vec3 L = c.size_m;
  insert_particles(sys.particles(), InsertionRegion::box({0, 0, 0}, {L.x, L.y, c.fill_height_m}), c.setup.particles.count,
                   c.setup.particles.sizes, c.setup.particles.material, c.setup.particles.density_kg_m3, c.setup.seed,
                   "particles.count");
  const Vec3 normals[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  const Vec3 points[6] = {{0, 0, 0}, {L.x, 0, 0}, {0, 0, 0}, {0, L.y, 0}, {0, 0, 0}, {0, 0, L.z}};
  const char* names[6] = {"x_min", "x_max", "y_min", "y_max", "floor", "lid"};
  for (int k = 0; k < 6; ++k) {
    PlaneWall w;
    w.name = names[k];
    w.material = c.wall_material;
    w.point_m = points[k];
    w.normal = normals[k];
    w.measure_force = k == 4;
    sys.add_plane(w);
  }
  sys.validate_pairs();
  const StageSpec settle = settling_stage("settle", kSettleMinTime_s, c.max_time_s, c.ke_threshold_J,
                                          [&sys] { return kinetic_energy_per_particle_J(sys); }, 0.0, 1.0);
  StageReport report = run_stage(sys, settle, ctx, c.setup.output.interval_s);

  double top = 0, mean_z = 0, solid = 0;
  for (std::size_t i = 0; i < sys.particles().size(); ++i) {
    top = std::max(top, sys.particles().position_m[i].z + sys.particles().radius_m[i]);
    mean_z += sys.particles().position_m[i].z;
    solid += 4.0 / 3.0 * M_PI * std::pow(sys.particles().radius_m[i], 3);
  }
  const std::size_t n = sys.particles().size();
  mean_z /= std::max<std::size_t>(n, 1);
  json result;
  result["particles"] = n;
  result["steps"] = sys.step_count();
  result["simulated_s"] = sys.time_s();
  result["time_step_s"] = settings.time_step_s;
  result["rayleigh_time_step_s"] = c.setup.rayleigh_step_s;
  result["stages"] = json::array({report.to_json()});
  result["bed_top_m"] = top;
  result["mean_height_m"] = mean_z;
  // Packing fraction of the bed: solid volume over the box cross-section times twice the mean height.
  result["packing_fraction"] = solid / (L.x * L.y * 2.0 * mean_z);
  // Poured bulk density (Tables 3.3, 3.4 give 1300 / 1560 kg/m^3 for LHS-1 / LMS-1).
  result["bulk_density_kg_m3"] = result["packing_fraction"].get<double>() * c.setup.particles.density_kg_m3;
  result["floor_force_N"] = sys.plane_force_N(4).z;
  double weight = 0;
  for (std::size_t i = 0; i < n; ++i) weight -= sys.particles().mass_kg(i) * settings.gravity_m_s2.z;
  result["weight_N"] = weight;
  result["kinetic_energy_per_particle_J"] = kinetic_energy_per_particle_J(sys);
  result["contacts"] = sys.stats().contacts;
  result["neighbor_builds"] = sys.neighbor_builds();
  if (!ctx.output_dir.empty()) {
    if (c.setup.output.csv) write_particles_csv(ctx.output_dir + "/particles.csv", sys.particles());
    if (c.setup.output.vtk) {
      write_particles_vtk(ctx.output_dir + "/particles.vtk", sys.particles());
      write_walls_vtk(ctx.output_dir + "/walls.vtk", sys.planes(), sys.cylinders(), 0.5 * std::max(L.x, L.y));
    }
  }
  return result;
}

RunCost cost(const json& resolved) {
  const BoxSettleConfig c = read(resolved, nullptr);
  return {c.setup.particles.count, "particles.count", c.setup.settings.time_step_s, c.max_time_s, "settle.max_time_s"};
}

}  // namespace

const Experiment& box_settle_experiment() {
  static const Experiment e{"box_settle", "particles settle under gravity in a closed box", resolve_by_reading<read>, run, cost};
  return e;
}

}  // namespace regocal
