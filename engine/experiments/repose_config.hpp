#pragma once
// The repose experiment's config and result, shared by the two backends that run it: the embedded
// engine (engine/experiments/repose.cpp) and LIGGGHTS (engine/liggghts/). Both read a config with
// read_repose_config, so the same fields mean the same run, and both build result.json with
// repose_result_json from what their stages measured, so every read-out operator reads both alike.
// Engine-internal (not part of the engine API).
#include <cstddef>
#include <string>

#include "engine/config/config_reader.hpp"
#include "engine/readout/repose_angle.hpp"
#include "engine/system/simulation_setup.hpp"

namespace regocal {

struct ReposeConfig {
  SimulationSetup setup;
  std::string fidelity;
  double cylinder_radius_m = 0, cylinder_height_m = 0, fill_height_m = 0;
  int cylinder_material = 0, plate_material = 0;
  double plate_radius_m = 0;
  double fill_packing_fraction = 0;    // solid fraction assumed for the settled column (sets the count)
  double insert_packing_fraction = 0;  // of the loose insertion region
  double fill_max_time_s = 0, fill_ke_J = 0;
  double lift_speed_m_s = 0, lift_max_time_s = 0, lift_clearance_m = 0;
  double rest_max_time_s = 0, rest_ke_J = 0;
  ReposeReadoutOptions readout;
};

// Stage timing (named, with the reason), the same in both backends:
// The loose column is inserted at rest, so the kinetic-energy criterion would hold at once: it is
// first tested when the top layer has fallen to the floor (free fall from the insertion top) plus
// this margin, in which the first landing impacts run through the column.
inline constexpr double kFillLandingMargin_s = 0.05;
// The rim's clearance above the heap is tested every 2 ms: at the fastest lab lift (0.1 m/s,
// Table 3.12) the rim rises 0.2 mm in that time, 10-15 % of the default clearance of 2 radii, so
// the lift ends within that of the clearance asked for.
inline constexpr double kLiftCheckInterval_s = 0.002;
// The rest stage runs at least 50 ms (2.5 times a grain's free fall over one 2 mm diameter) before
// its criterion is tested, so a heap the rim has only just cleared always has time to relax.
inline constexpr double kRestMinTime_s = 0.05;
// Validates a repose config (fidelity defaults filled in first) and records its canonical form in
// `resolved` (may be null). Throws ConfigError naming the field.
ReposeConfig read_repose_config(const json& config, json* resolved);

// Top of the loose insertion region [m]: tall enough to hold the column's particles at
// insert_packing_fraction inside the tube's radius less one largest radius (and never below the
// fill height), plus one largest radius. Both backends insert into this region.
double repose_insert_top_m(const ReposeConfig& c);

// What the stages of one run measured, whichever backend ran them.
struct ReposeMeasures {
  std::size_t particles_struck = 0;  // fill: struck off at the levelling
  std::size_t column_particles = 0;  // fill: left in the levelled column
  std::size_t particles_lost = 0;    // left the plate (removed)
  double column_top_m = 0;           // top of the levelled column's highest grain
  double column_solid_m3 = 0;        // solid volume of the levelled column
  double lift_height_m = 0;          // rim height where the lift ended
  json stages = json::array();       // one {name, simulated_s, steps, criterion_*, wall_s} per stage
  long steps = 0;
  double simulated_s = 0;
  double time_step_s = 0;
  double kinetic_energy_per_particle_J = 0;  // at the end of the run
};

// result.json of a repose run: the read-out of the heap with every operator, the counts and
// heights of every stage, and the final heap (compact, so another operator can re-read it later
// without a new DEM run). The backend adds its own fields (engine_version, wall_s, ...).
json repose_result_json(const ReposeConfig& c, const ReposeMeasures& m, const HeapParticles& heap,
                        const ReposeReadout& ro);

}  // namespace regocal
