#pragma once
// Runs one stage of an experiment (fill, settle, lift, rest, slide): steps until a criterion holds
// or a time limit passes, with a log line and a progress report per output interval and a cancel
// check. Every stage reports its simulated time, steps and the criterion value it reached.
#include <functional>
#include <string>

#include "engine/config/config_reader.hpp"
#include "engine/experiments/experiment.hpp"
#include "engine/system/system.hpp"

namespace regocal {

struct StageReport {
  std::string name;
  double simulated_s = 0;
  long steps = 0;
  double criterion_value = 0;  // e.g. kinetic energy per particle [J]
  double criterion_threshold = 0;
  bool criterion_met = false;
  double wall_s = 0;  // wall-clock time of the stage (a measurement: not part of any cache key)
  json to_json() const;
};

struct StageSpec {
  std::string name;
  double min_time_s = 0;   // the criterion is not tested before this
  double max_time_s = 0;   // the stage ends here even if the criterion does not hold
  double threshold = 0;    // criterion met when value() < threshold (ignored if no value function)
  std::function<double()> value;             // criterion value, checked every check_every_s
  std::function<bool()> done;                // alternative stop rule (e.g. cylinder cleared the heap)
  std::function<void()> every_step;          // per-step hook (walls, removal of lost particles)
  double check_every_s = 0.005;
  double progress_begin = 0, progress_end = 1;  // share of the whole run
};

StageReport run_stage(System& system, const StageSpec& spec, const RunContext& context, double output_interval_s);

// Kinetic energy per particle [J] (the settling criterion).
double kinetic_energy_per_particle_J(const System& system);

}  // namespace regocal
