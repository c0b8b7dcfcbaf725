#include "engine/system/simulation_setup.hpp"

#include "engine/system/time_step.hpp"

namespace regocal {

SimulationSetup read_simulation_setup(const FieldReader& root, long default_count) {
  FieldReader materials = root.object("materials");
  FieldReader pairs = root.object("pairs");
  SimulationSetup s{MaterialTable::from_config(materials, pairs), {}, {}, {}, 1, 0, 0.2};
  materials.finish();
  pairs.finish();
  s.seed = static_cast<std::uint64_t>(root.integer("seed", 0, 2147483647L, 1));

  FieldReader particles = root.object("particles");
  const std::string material = particles.text("material");
  s.particles.material = s.materials.index(material, particles.path_of("material"));
  s.particles.density_kg_m3 = s.materials.material(s.particles.material).density_kg_m3;
  s.particles.count = particles.integer("count", 1, 2000000, default_count);
  FieldReader sizes = particles.object("size_distribution");
  s.particles.sizes = SizeDistribution::from_config(sizes);
  sizes.finish();
  particles.finish();

  const Material& m = s.materials.material(s.particles.material);
  s.rayleigh_step_s = rayleigh_time_step_s(s.particles.sizes.min_radius_m(), m.density_kg_m3, m.shear_modulus_Pa(),
                                           m.poisson_ratio);
  FieldReader time = root.object_or_empty("time");
  // Above the critical (Rayleigh) step a run is unstable: refuse it rather than produce garbage.
  s.step_fraction = time.number("step_fraction", Range{0.0, 1.0, true, false}, kDefaultStepFraction);
  time.finish();
  s.settings.time_step_s = s.step_fraction * s.rayleigh_step_s;

  FieldReader safety = root.object_or_empty("safety");
  s.settings.max_overlap_fraction = safety.number("max_overlap_fraction", Range{0.0, 1.0, true, false}, 0.5);
  s.settings.max_speed_m_s = safety.number("max_speed_m_s", positive(1e4), 50.0);
  safety.finish();
  FieldReader neighbor = root.object_or_empty("neighbor");
  s.settings.skin_m = neighbor.number("skin_fraction", closed(0.05, 2.0), 0.5) * s.particles.sizes.max_radius_m();
  neighbor.finish();
  s.settings.gravity_m_s2 = root.vec3("gravity_m_s2", closed(-1000, 1000), Vec3{0, 0, -kLabGravity_m_s2});

  FieldReader output = root.object_or_empty("output");
  s.output.interval_s = output.number("interval_s", positive(1e6), 0.1);
  s.output.vtk = output.boolean("vtk", true);
  s.output.vtk_frames = output.boolean("vtk_frames", false);
  s.output.csv = output.boolean("csv", true);
  output.finish();
  return s;
}

}  // namespace regocal
