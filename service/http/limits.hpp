#pragma once
// Per-request limits, so that one request cannot take the machine: particles and simulated time
// per DEM evaluation, evaluations per calibration job. Checked on the canonical form of every
// config at submission (400 naming the field) and again before every evaluation a worker runs.
#include <cstddef>
#include <string>

#include "engine/config/config_reader.hpp"
#include "engine/experiments/experiment.hpp"

namespace regocal::http {

struct RequestLimits {
  long max_particles = 20000;          // particles of one evaluation, as its setup will insert them
  // Upper bound of simulated time of one evaluation (every replicate seed counted). 120 s: the
  // shipped quick jobs need 54 s (repose quick: 13.5 s of stage caps x 4 seeds).
  double max_simulated_time_s = 120.0;
  // Particle-steps of one evaluation (particles x steps, every replicate seed summed): the work a
  // run does. 2e11 is ~10 h of one core at the ~5e6 particle-steps per second measured in
  // docs/benchmarks.md; every shipped config fits (tests/service/admission_test.cpp).
  double max_particle_steps = 2e11;
  double max_wall_s = 86400.0;         // wall-clock time of one request (job, simulation, diagnosis)
  int max_budget = 200;                // DEM evaluations of one calibration job
  std::size_t max_body_bytes = 1 << 20;
};

// Upper bound of the simulated time of a run from its canonical form: the sum of every stage cap
// (each "max_time_s" leaf) plus, for a sliding stage, slide.distance_m / disc.sliding_speed_m_s.
double simulated_time_bound_s(const json& canonical);

// The cost of one evaluation from its config (a replicate config: every seed summed), from the
// engine's estimate_run_cost: nothing is set up or run.
struct EvaluationCost {
  RunCost run;       // of one seed
  int seeds = 1;
  double particle_steps() const { return run.particle_steps() * seeds; }
};
EvaluationCost evaluation_cost(const json& config);

// Throws ConfigError naming `prefix` + the field ("particles.count", "settle.max_time_s",
// "cell.layer_thickness_diameters", "particles.size_distribution") when the canonical form of one
// evaluation exceeds the limits: its particle count (computed from the geometry where the
// experiment derives it), its simulated time, and its particle-steps (the message gives the
// estimate and what it is made of).
void check_evaluation_limits(const json& canonical, const RequestLimits& limits, const std::string& prefix = "");

}  // namespace regocal::http
