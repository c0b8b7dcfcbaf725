#pragma once
// The engine's error types, in one place below every room that throws them: the integrator
// (engine/system/) raises BlowUpError without knowing the experiments above it, and db/, optimizer/
// and service/ catch them through the engine API (docs/architecture.md). All derive from
// std::runtime_error; the edges turn them into exit codes (CLI: 3 invalid input, 4 simulation
// stopped) or HTTP 4xx/5xx.
#include <stdexcept>
#include <string>

namespace regocal {

// A bad value in a config, job spec or request. `field` is the dotted path of the offending field
// ("materials.regolith.youngs_modulus_Pa"); empty for the config as a whole.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string field, const std::string& message);
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

// Raised when a run must stop: numerical blow-up, a cancelled job. The message names step and particle.
class SimulationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The numerical blow-ups a smaller time step can avoid: a non-finite state, a particle faster than
// safety.max_speed_m_s, a wall overlap too deep, a grain through the pin's face. (A cancelled run,
// a timed-out stage or a squeezed-out layer are plain SimulationErrors.) EngineEvaluator retries
// these with half the time step (engine/evaluator/evaluator.hpp).
class BlowUpError : public SimulationError {
 public:
  using SimulationError::SimulationError;
};

}  // namespace regocal
