#include "engine/experiments/stage_runner.hpp"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "engine/io/particle_output.hpp"

namespace regocal {

json StageReport::to_json() const {
  return {{"name", name},
          {"simulated_s", simulated_s},
          {"steps", steps},
          {"criterion_value", criterion_value},
          {"criterion_threshold", criterion_threshold},
          {"criterion_met", criterion_met},
          {"wall_s", wall_s}};
}

double kinetic_energy_per_particle_J(const System& system) {
  const std::size_t n = system.particles().size();
  return n ? kinetic_energy_J(system.particles()) / static_cast<double>(n) : 0.0;
}

bool StageSpec::is_valid(std::string* why) const {
  auto fail = [&](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  if (name.empty()) return fail("a stage needs a name (it is reported and logged)");
  if (!(max_time_s > 0) || !std::isfinite(max_time_s)) return fail("max_time_s must be positive and finite");
  if (!(min_time_s >= 0)) return fail("min_time_s must be >= 0");
  if (!(check_every_s > 0) || !std::isfinite(check_every_s)) return fail("check_every_s must be positive and finite");
  if (!(progress_begin >= 0 && progress_begin <= progress_end && progress_end <= 1)) {
    return fail("the progress share must satisfy 0 <= progress_begin <= progress_end <= 1");
  }
  if (min_time_s > 0 && !value && !done) return fail("min_time_s is set but there is no criterion (value or done)");
  return true;
}

StageSpec settling_stage(std::string name, double min_time_s, double max_time_s, double threshold,
                         std::function<double()> value, double progress_begin, double progress_end) {
  StageSpec s;
  s.name = std::move(name);
  s.min_time_s = min_time_s;
  s.max_time_s = max_time_s;
  s.threshold = threshold;
  s.value = std::move(value);
  s.progress_begin = progress_begin;
  s.progress_end = progress_end;
  return s;
}

StageSpec until_stage(std::string name, double max_time_s, std::function<bool()> done, double check_every_s,
                      double progress_begin, double progress_end) {
  StageSpec s;
  s.name = std::move(name);
  s.max_time_s = max_time_s;
  s.done = std::move(done);
  s.check_every_s = check_every_s;
  s.progress_begin = progress_begin;
  s.progress_end = progress_end;
  return s;
}

StageReport run_stage(System& system, const StageSpec& spec, const RunContext& context, double output_interval_s) {
  if (std::string why; !spec.is_valid(&why)) throw std::invalid_argument("stage '" + spec.name + "': " + why);
  const auto wall0 = std::chrono::steady_clock::now();
  StageReport r;
  r.name = spec.name;
  r.criterion_threshold = spec.threshold;
  const double dt = system.settings().time_step_s;
  const double t0 = system.time_s();
  const long s0 = system.step_count();
  const long check_every = std::max<long>(1, std::lround(spec.check_every_s / dt));
  const long log_every = std::max<long>(1, std::lround(output_interval_s / dt));
  const long max_steps = std::max<long>(1, std::lround(spec.max_time_s / dt));
  const long min_steps = std::lround(spec.min_time_s / dt);
  for (long k = 1; k <= max_steps; ++k) {
    system.step();
    if (spec.every_step) spec.every_step();
    // Every step, not every output interval: an interval can take minutes of wall time for a large
    // run, and a server stopping on SIGTERM must end its runs within seconds. One relaxed load.
    if (context.cancel && context.cancel->load(std::memory_order_relaxed)) {
      throw SimulationError("cancelled at step " + std::to_string(system.step_count()));
    }
    if (k % log_every == 0 || k == max_steps) {
      if (context.progress) {
        double f = spec.progress_begin + (spec.progress_end - spec.progress_begin) * static_cast<double>(k) / max_steps;
        context.progress({spec.name, f, spec.name + ": " + state_log_line(system)});
      }
    }
    if (k >= min_steps && k % check_every == 0) {
      bool stop = false;
      if (spec.value) {
        r.criterion_value = spec.value();
        stop = r.criterion_value < spec.threshold;
      }
      if (spec.done) stop = spec.done() && (!spec.value || stop);
      if (stop) {
        r.criterion_met = true;
        break;
      }
    }
  }
  if (spec.value) r.criterion_value = spec.value();
  r.simulated_s = system.time_s() - t0;
  r.steps = system.step_count() - s0;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return r;
}

}  // namespace regocal
