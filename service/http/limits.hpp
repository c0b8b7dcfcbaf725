#pragma once
// Per-request limits, so that one request cannot take the machine: particles and simulated time
// per DEM evaluation, evaluations per calibration job. Checked on the canonical form of every
// config at submission (400 naming the field) and again before every evaluation a worker runs.
#include <cstddef>
#include <string>

#include "engine/config/config_reader.hpp"

namespace regocal::http {

struct RequestLimits {
  long max_particles = 20000;          // particles.count of one evaluation
  // Upper bound of simulated time of one evaluation (every replicate seed counted). 120 s: the
  // shipped quick jobs need 54 s (repose quick: 13.5 s of stage caps x 4 seeds).
  double max_simulated_time_s = 120.0;
  int max_budget = 200;                // DEM evaluations of one calibration job
  std::size_t max_body_bytes = 1 << 20;
};

// Upper bound of the simulated time of a run from its canonical form: the sum of every stage cap
// (each "max_time_s" leaf) plus, for a sliding stage, slide.distance_m / disc.sliding_speed_m_s.
double simulated_time_bound_s(const json& canonical);

// Throws ConfigError naming `prefix` + the field ("particles.count", "settle.max_time_s") when the
// canonical form of one evaluation exceeds the limits. Pin-on-disc derives its particle count from
// the cell geometry at run time, so only configs that state particles.count are checked on it.
void check_evaluation_limits(const json& canonical, const RequestLimits& limits, const std::string& prefix = "");

}  // namespace regocal::http
