#pragma once
// What a LIGGGHTS repose run printed (the deck's "REGOCAL ..." lines and LIGGGHTS' own "Loop time"
// lines) and the final heap it dumped, read back into the measures both backends report.
// Engine-internal (engine/liggghts/ only).
#include <string>
#include <vector>

#include "engine/experiments/repose_config.hpp"

namespace regocal {

struct LiggghtsStage {
  std::string name;
  double begin_time_s = 0, end_time_s = 0;
  long begin_step = 0, end_step = 0;
  bool ended = false, met = false;
  double value = 0;  // the criterion reached: kinetic energy per particle [J], or the lift's clearance [m]
  double rim_m = 0;  // lift only: the rim's height at the end
  double begin_wall_s = 0, end_wall_s = 0;  // when its lines came (the caller's clock)
};

struct LiggghtsLog {
  long inserted = -1;  // -1: the line never came
  long column_atoms = -1;
  double column_top_m = 0;
  long final_atoms = -1;
  double final_time_s = 0, final_ke_J = 0;
  long final_step = 0;
  std::vector<LiggghtsStage> stages;
  double loop_s = 0;          // sum of LIGGGHTS' "Loop time of T on N procs for S steps with A atoms"
  double particle_steps = 0;  // sum of S x A over the same lines
  std::vector<std::string> errors;  // lines starting with "ERROR"
  // Reads one line of the run's output (the others are ignored); `wall_s` is the caller's clock when
  // the line came, recorded at the stages' begin and end lines.
  void read_line(const std::string& line, double wall_s = 0);
  const LiggghtsStage* stage(const std::string& name) const;
};

// True when a LIGGGHTS launch failed in Open MPI's start-up, before the deck began: a non-zero exit,
// no line of the deck's ("REGOCAL inserted" or a stage) came, and its output names MPI_Init or
// Open MPI's runtime ("ompi_rte_init", "orte_init"). Seen once in CI on this machine: "Unable to start a
// daemon on the local node" while another LIGGGHTS test started beside it; the same run passed when
// launched again. Such a launch computed nothing, so the backend launches it again (liggghts_evaluator.cpp).
bool liggghts_mpi_startup_failed(int exit_code, const std::vector<std::string>& output_tail, const LiggghtsLog& log);

struct LiggghtsDump {
  HeapParticles heap;
  double max_speed_m_s = 0;
  bool finite = true;  // every position and velocity finite
};

// Reads the deck's final dump ("ITEM: ATOMS id x y z radius vx vy vz"); throws SimulationError
// naming the file when it is missing or malformed.
LiggghtsDump read_liggghts_dump(const std::string& path);

}  // namespace regocal
