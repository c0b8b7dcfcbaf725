#pragma once
// The config sections every experiment shares, read once, the same way for all:
//   "seed", "materials", "pairs", "particles" {material, count, size_distribution}, "time"
//   {step_fraction}, "safety" {max_overlap_fraction, max_speed_m_s}, "neighbor" {skin_fraction},
//   "gravity_m_s2", "output" {interval_s, vtk, csv}.
#include <cstdint>
#include <string>

#include "engine/config/config_reader.hpp"
#include "engine/materials/material_table.hpp"
#include "engine/particles/size_distribution.hpp"
#include "engine/system/system.hpp"

namespace regocal {

// time.step_fraction when a config gives none: the time step as a fraction of the Rayleigh time.
constexpr double kDefaultStepFraction = 0.2;

struct ParticleSpec {
  int material = 0;
  double density_kg_m3 = 0;
  long count = 0;
  SizeDistribution sizes = SizeDistribution::monodisperse(1e-3);
};

struct OutputSettings {
  double interval_s = 0.1;  // log line (and VTK frame when vtk_frames) every interval
  bool vtk = true;          // final state as VTK
  bool vtk_frames = false;  // also one VTK file per interval
  bool csv = true;          // final state as CSV
};

struct SimulationSetup {
  MaterialTable materials;
  SystemSettings settings;
  ParticleSpec particles;
  OutputSettings output;
  std::uint64_t seed = 1;
  double rayleigh_step_s = 0;
  double step_fraction = kDefaultStepFraction;
};

// Reads the shared sections from the root of a config. `default_count` is used when
// particles.count is absent (experiments derive it from their fidelity level).
SimulationSetup read_simulation_setup(const FieldReader& root, long default_count);

}  // namespace regocal
