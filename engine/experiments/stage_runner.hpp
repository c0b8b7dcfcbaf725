#pragma once
// Runs one stage of an experiment (fill, settle, lift, rest, slide): steps until a criterion holds
// or a time limit passes, with a log line and a progress report per output interval and a cancel
// check at every step. Every stage reports its simulated time, steps and the criterion value it reached.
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

// How often a stage tests its criterion unless it says otherwise: 5 ms is a few hundred steps of
// the quick grains (dt ~ 1e-5 s), so the test costs nothing next to the steps, and a settling
// criterion is met at most 5 ms late.
inline constexpr double kDefaultStageCheckInterval_s = 0.005;

struct StageSpec {
  std::string name;
  double min_time_s = 0;   // the criterion is not tested before this
  double max_time_s = 0;   // the stage ends here even if the criterion does not hold
  double threshold = 0;    // criterion met when value() < threshold (ignored if no value function)
  std::function<double()> value;             // criterion value, checked every check_every_s
  std::function<bool()> done;                // alternative stop rule (e.g. cylinder cleared the heap)
  std::function<void()> every_step;          // per-step hook (walls, removal of lost particles)
  double check_every_s = kDefaultStageCheckInterval_s;
  double progress_begin = 0, progress_end = 1;  // share of the whole run

  // False, with the reason in `why` (may be null), for a spec run_stage cannot run as meant: an
  // empty name, max_time_s not positive and finite, min_time_s negative, check_every_s not
  // positive, a progress share outside 0 <= begin <= end <= 1, or neither value nor done while a
  // min_time_s asks for a criterion. (In the spirit of Ceres' Solver::Options::IsValid.)
  bool is_valid(std::string* why) const;
};

// The two shapes of stage the experiments use, filled in one place (every_step and the other
// fields can be set on the result):
// settles until `value()` (e.g. kinetic energy per particle) is below `threshold`, tested from
// `min_time_s` on, or until `max_time_s`;
StageSpec settling_stage(std::string name, double min_time_s, double max_time_s, double threshold,
                         std::function<double()> value, double progress_begin, double progress_end);
// runs until `done()` holds, tested every `check_every_s`, or until `max_time_s`.
StageSpec until_stage(std::string name, double max_time_s, std::function<bool()> done, double check_every_s,
                      double progress_begin, double progress_end);

// Throws std::invalid_argument naming the stage when !spec.is_valid() (a programming error, not a
// config error: the experiments derive every spec from validated config fields).
StageReport run_stage(System& system, const StageSpec& spec, const RunContext& context, double output_interval_s);

// Kinetic energy per particle [J] (the settling criterion).
double kinetic_energy_per_particle_J(const System& system);

}  // namespace regocal
