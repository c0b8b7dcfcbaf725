#pragma once
// The run cache in front of the embedded engine, as the CLI commands that run jobs use it: every
// DEM run goes through the database at `db_path`, so nothing is simulated twice. Under mpirun the
// cache's inner evaluator is the MPI farm (service/common/mpi_farm.hpp) instead: rank 0 looks each
// run up and sends only the missing ones to the worker ranks, and stores what comes back.
#include <string>

#include "db/cached_evaluator.hpp"
#include "db/database.hpp"
#include "service/common/mpi_farm.hpp"

namespace regocal {

// The evaluator that runs what the cache misses: the farm when there is one, else the engine.
inline Evaluator& engine_or_farm(EngineEvaluator& engine) {
  if (MpiFarmEvaluator* farm = mpi_farm()) return *farm;
  return engine;
}

// The cache options for `inner`: as many misses at once as the farm has worker ranks.
inline CachedEvaluatorOptions cache_options_for(const Evaluator& inner) {
  CachedEvaluatorOptions o;
  if (MpiFarmEvaluator* farm = mpi_farm(); farm && &inner == farm) o.inner_slots = static_cast<std::size_t>(farm->worker_ranks());
  return o;
}

class CachedEngine {
 public:
  explicit CachedEngine(const std::string& db_path)
      : db_(db_path), inner_(engine_or_farm(engine_)), cached_(db_, inner_, cache_options_for(inner_)) {}
  CachedEngine(const CachedEngine&) = delete;
  CachedEngine& operator=(const CachedEngine&) = delete;

  Evaluator& evaluator() { return cached_; }

 private:
  Database db_;
  EngineEvaluator engine_;
  Evaluator& inner_;
  CachedEvaluator cached_;
};

}  // namespace regocal
