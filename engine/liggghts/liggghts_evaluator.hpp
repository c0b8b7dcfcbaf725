#pragma once
// The LIGGGHTS backend: the second Evaluator behind the seam (engine/evaluator/evaluator.hpp), for
// an experiment config that says "engine": "liggghts". It writes the LIGGGHTS deck from the same
// config fields the embedded engine reads (engine/liggghts/liggghts_deck.hpp), runs `liggghts` (or
// `mpirun -np N liggghts`), reads the final positions back and passes them to regocal's own
// read-out operators, so every operator reads both engines alike. Only the repose experiment so
// far. EngineEvaluator hands such configs here, so the CLI, the service, the run cache and the MPI
// farm run them without knowing which engine does.
//
// Config fields (beside the repose experiment's own):
//   "engine": "regocal" (default: the embedded engine) | "liggghts"
//   "liggghts": {"ranks": N}  MPI ranks of one run, 1..256 (default 1); only with "engine": "liggghts".
// The canonical form (the cache key) adds "liggghts": {"version": "LIGGGHTS-PUBLIC 3.8.0, compiled
// ..."} beside regocal's engine_version (which versions the deck writer and the read-out): a changed
// LIGGGHTS or a changed rank count (LIGGGHTS is not bitwise the same across domain decompositions)
// is a different run.
#include "engine/evaluator/evaluator.hpp"

namespace regocal {

// True when the config (or a replicate config) says "engine": "liggghts".
bool names_liggghts(const json& config);

// The canonical form of a config that names LIGGGHTS: the repose experiment's resolved form plus
// experiment, engine_version, engine and liggghts {ranks, version}. Throws ConfigError naming the
// field for anything LIGGGHTS cannot run (another experiment: on "engine"; JKR and the rest:
// liggghts_deck.hpp), and on "engine" when no LIGGGHTS is installed.
json liggghts_canonical_form(const json& config);

class LiggghtsEvaluator final : public Evaluator {
 public:
  // One config (a replicate config runs each seed); every result carries engine "liggghts" and
  // liggghts {version, ranks, seed, loop_s, particle_steps, particle_steps_per_s, command}, beside the
  // fields the embedded engine's repose result has. SimulationError when LIGGGHTS fails (with its
  // last lines), blows up (a non-finite or too fast particle: safety.max_speed_m_s) or is cancelled.
  Evaluation evaluate(const json& config, const RunContext& context) override;
  // Side by side on the context's threads, one LIGGGHTS process (of liggghts.ranks ranks) per run.
  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override;
};

}  // namespace regocal
