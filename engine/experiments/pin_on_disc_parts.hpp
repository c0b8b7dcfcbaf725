#pragma once
// The steps of experiment `pin_on_disc` (engine/experiments/pin_on_disc.cpp composes them):
//   pin_on_disc_config.cpp  the config and its validation (read);
//   pin_on_disc_setup.cpp   the cell: simulant, disc, side walls, the load-controlled pin mesh;
//   pin_on_disc_stages.cpp  fill, lowering the pin, settle under the load, slide with wear,
//                           recirculation and sampling (the time series);
//   pin_on_disc_readout.cpp steady-state statistics, the result fields and the files.
// Internal to the experiment: nothing outside engine/experiments/pin_on_disc*.cpp includes this.
#include <string>
#include <vector>

#include "engine/experiments/experiment.hpp"
#include "engine/experiments/stage_runner.hpp"
#include "engine/system/simulation_setup.hpp"
#include "engine/system/system.hpp"
#include "engine/wear/archard.hpp"

namespace regocal::pin_on_disc {

// The lab's run labels (Tables 4.1 / 4.5): 2, 6, 15 and 30 minutes at 0.1 m/s.
inline const char* const kRunLabels[4] = {"R2", "R6", "R15", "R30"};

struct PinOnDiscConfig {
  SimulationSetup setup;
  // pin
  int pin_material = 0;
  double pressure_Pa = 0, length_m = 0, full_width_m = 0, height_m = 0;
  double slice_width_diameters = 0, front_height_diameters = 0, triangle_size_diameters = 0, lead_angle_deg = 90;
  double dashpot_N_s_m = 0, mass_kg = 0;  // mass 0 = slice mass
  // disc and cell
  int disc_material = 0, side_wall_material = 0;
  double sliding_speed_m_s = 0, layer_thickness_diameters = 0, feed_length_diameters = 0, packing_fraction = 0;
  // wear
  WearModel wear_physical;
  double acceleration = 1;
  long apply_every_steps = 100;
  // false: wear volume and depth are booked per triangle but the vertices stay put, so the run's
  // trajectory does not depend on k (the mass change is then exactly linear in k, eq. 2.41).
  bool deform_mesh = true;
  // stages
  double settle_min_s = 0, settle_max_s = 0, settle_pin_speed_m_s = 0, settle_ke_J = 0;
  double slide_distance_m = 0, sample_interval_m = 0, steady_from_fraction = 0.5;
  double max_cof_drift = 0.1, max_depth_over_radius = 0.05;
  long recirculate_every_steps = 50;
  // lab data (Tables 4.1 / 4.5) for the side-by-side comparison
  std::string simulant, lab_source;
  std::vector<double> run_distances_m;
  double measured_g[4] = {0, 0, 0, 0};
};

// Validates a config (errors name the field) and records its canonical form in *resolved.
PinOnDiscConfig read(const json& config, json* resolved);

// The particles build_cell inserts: the layer over pin and feed zone at the packing fraction.
long layer_particle_count(const PinOnDiscConfig& c);

// The built cell: the system and what the stages need to find in it.
struct PinCell {
  double d_ref_m = 0, r_max_m = 0, r_min_m = 0;  // reference diameter (of the mean volume), radii
  double slice_width_m = 0, feed_length_m = 0, face_area_m2 = 0, full_area_m2 = 0;
  double front_height_m = 0, pin_bottom_start_m = 0;  // pin_z0: the face's height before any motion
  int nx = 0, ny = 0;                                 // face cells (the face's triangles come first)
  int disc_plane = 0, trailing_plane = 0, pin_mesh = 0;
  double pin_bottom_z(const System& sys) const;
};

// Inserts the simulant loosely over pin + feed zone and adds every wall and the pin (held above).
PinCell build_cell(System& sys, const PinOnDiscConfig& c);

// The sampled series of the slide stage (one entry per sample; entry 0 at s = 0).
struct Series {
  // archard_work_J: the work the wear law counts (shear work, plus rolling work with
  // wear.count_rolling_work; F v_R dt for the force-velocity law).
  std::vector<double> distance_m, cof, displacement_m, shear_work_J, rolling_work_J, archard_work_J, wear_volume_m3,
      depth_m, contacts, fx_sum_N, fz_sum_N, steps;
};

struct StagesOutcome {
  StageReport fill, settle, slide;
  double settled_gap_m = 0;
  long recirculated = 0, thrown_over = 0;
  Series series;
};

// fill -> lower the pin onto the layer -> settle under the load -> slide with wear.
StagesOutcome run_stages(System& sys, const PinCell& cell, const PinOnDiscConfig& c, const RunContext& ctx);

// The wear volume of the pin's worn face (its first 2 nx ny triangles).
double face_volume_m3(const MeshWall& pin, const PinCell& cell);

// Steady-state statistics, every result field and (with ctx.output_dir) the files.
json read_out(System& sys, const PinCell& cell, const PinOnDiscConfig& c, const StagesOutcome& o, const RunContext& ctx);

}  // namespace regocal::pin_on_disc
