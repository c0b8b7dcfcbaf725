#include "engine/experiments/stage_runner.hpp"

#include <chrono>
#include <cmath>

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

StageReport run_stage(System& system, const StageSpec& spec, const RunContext& context, double output_interval_s) {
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
    if (k % log_every == 0 || k == max_steps) {
      if (context.cancel && context.cancel->load()) throw SimulationError("cancelled at step " + std::to_string(system.step_count()));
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
