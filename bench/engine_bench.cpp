// regocal_bench: times the DEM engine on dense systems with the contact model LIGGGHTS runs in
// bench/liggghts/ (Hertz-Mindlin + tangential history + EPSD rolling, same material and step):
//   cylinder_5000: 5,000 spheres (d = 1 mm) settling in a 20 mm tube, 20,000 steps
//   cylinder_5000_jkr: the same with JKR adhesion between grains (surface energy 0.005 J/m^2, the
//                  calibrated LHS-1 range Bond-scaled to 1 mm): the contact law of every shipped job
//   box_20000:     20,000 spheres settling in a 20 x 20 mm box, 10,000 steps
//   box_100000:    100,000 spheres settling in a 50 x 40 mm box (the same column height), 1,000 steps:
//                  with box_20000, shows whether the cost and the memory grow linearly in N
// Prints particle-steps per second at each thread count (median of the repeats) and bytes per
// particle, as a Markdown table for docs/benchmarks.md. Usage:
//   regocal_bench [--case cylinder_5000|cylinder_5000_jkr|box_20000|box_100000|all] [--threads 1,2] [--repeats 3] [--steps N]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "engine/evaluator/concurrency.hpp"
#include "engine/materials/material_table.hpp"
#include "engine/particles/insertion.hpp"
#include "engine/system/system.hpp"
#include "engine/system/time_step.hpp"

using namespace regocal;

namespace {

const double kRadius = 5e-4, kDensity = 2500, kE = 1e7, kNu = 0.25;

// The cylinder cases (cylinder_5000, cylinder_5000_jkr) share their geometry and step count.
bool cylinder_case(const std::string& name) { return name.rfind("cylinder_5000", 0) == 0; }

MaterialTable bench_materials(double surface_energy_J_m2) {
  json m = {{"grain", {{"density_kg_m3", kDensity}, {"youngs_modulus_Pa", kE}, {"poisson_ratio", kNu}}}};
  json p = {{"grain-grain", {{"restitution", 0.5}, {"sliding_friction", 0.5}, {"rolling_friction", 0.1}}}};
  if (surface_energy_J_m2 > 0) p["grain-grain"]["surface_energy_J_m2"] = surface_energy_J_m2;
  return MaterialTable::from_config(FieldReader(m, "materials", nullptr), FieldReader(p, "pairs", nullptr));
}

System make_case(const std::string& name, int threads) {
  SystemSettings s;
  s.time_step_s = 0.2 * rayleigh_time_step_s(kRadius, kDensity, kE / (2 * (1 + kNu)), kNu);
  s.skin_m = 0.5 * kRadius;
  s.threads = threads;
  System sys(bench_materials(name == "cylinder_5000_jkr" ? 0.005 : 0.0), s);
  PlaneWall floor;
  sys.add_plane(floor);
  if (cylinder_case(name)) {
    insert_particles(sys.particles(), InsertionRegion::cylinder(0, 0, 0.010, 0.0, 0.040), 5000,
                     SizeDistribution::monodisperse(kRadius), 0, kDensity, 32452843, "count");
    CylinderWall c;
    c.radius_m = 0.010;
    c.height_m = 0.045;
    sys.add_cylinder(c);
  } else {
    // box_20000 or box_100000: the same column height over a 5x larger base.
    const bool large = name == "box_100000";
    const double x_m = large ? 0.05 : 0.02, y_m = large ? 0.04 : 0.02;
    insert_particles(sys.particles(), InsertionRegion::box({0, 0, 0}, {x_m, y_m, 0.16}), large ? 100000 : 20000,
                     SizeDistribution::monodisperse(kRadius), 0, kDensity, 32452843, "count");
    const Vec3 normals[4] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}};
    const Vec3 points[4] = {{0, 0, 0}, {x_m, 0, 0}, {0, 0, 0}, {0, y_m, 0}};
    for (int k = 0; k < 4; ++k) {
      PlaneWall w;
      w.normal = normals[k];
      w.point_m = points[k];
      sys.add_plane(w);
    }
  }
  return sys;
}

struct Sample {
  double particle_steps_per_s;
  double bytes_per_particle;
  std::size_t contacts;
};

Sample run_case(const std::string& name, int threads, long steps) {
  System sys = make_case(name, threads);
  sys.step();  // first list build and forces outside the timed loop (as LIGGGHTS' `run 1`)
  const auto t0 = std::chrono::steady_clock::now();
  sys.run(steps);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return {static_cast<double>(sys.particles().size()) * steps / wall, sys.bytes_per_particle(), sys.stats().contacts};
}

}  // namespace

int main(int argc, char** argv) {
  regocal::reexec_with_openmp_wait_policy(argv);  // as the product does (engine/evaluator/concurrency.hpp)
  const std::vector<std::string> known = {"cylinder_5000", "cylinder_5000_jkr", "box_20000", "box_100000"};
  std::vector<std::string> cases = known;
  std::vector<int> threads = {1, 2};
  int repeats = 3;
  long steps_override = 0;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "regocal_bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--case") {
      std::string c = next();
      if (c != "all") cases = {c};
    } else if (a == "--threads") {
      threads.clear();
      std::string t = next();
      for (size_t p = 0; p < t.size();) {
        size_t q = t.find(',', p);
        threads.push_back(std::stoi(t.substr(p, q - p)));
        p = q == std::string::npos ? t.size() : q + 1;
      }
    } else if (a == "--repeats") {
      repeats = std::stoi(next());
    } else if (a == "--steps") {
      steps_override = std::stol(next());
    } else {
      std::fprintf(stderr, "usage: regocal_bench [--case cylinder_5000|cylinder_5000_jkr|box_20000|box_100000|all] [--threads 1,2] [--repeats 3] [--steps N]\n");
      return 2;
    }
  }
  std::printf("| case | threads | particle-steps/s (median of %d) | per thread | bytes/particle | contacts at end |\n", repeats);
  std::printf("|---|---|---|---|---|---|\n");
  for (const auto& c : cases) {
    if (std::find(known.begin(), known.end(), c) == known.end()) {
      std::fprintf(stderr, "regocal_bench: unknown case '%s'\n", c.c_str());
      return 2;
    }
    const long steps = steps_override > 0 ? steps_override : (cylinder_case(c) ? 20000 : c == "box_20000" ? 10000 : 1000);
    for (int t : threads) {
      std::vector<Sample> s;
      for (int r = 0; r < repeats; ++r) s.push_back(run_case(c, t, steps));
      std::sort(s.begin(), s.end(), [](auto& a, auto& b) { return a.particle_steps_per_s < b.particle_steps_per_s; });
      const Sample& m = s[s.size() / 2];
      std::printf("| %s | %d | %.3g | %.3g | %.0f | %zu |\n", c.c_str(), t, m.particle_steps_per_s, m.particle_steps_per_s / t,
                  m.bytes_per_particle, m.contacts);
      std::fflush(stdout);
    }
  }
  return 0;
}
