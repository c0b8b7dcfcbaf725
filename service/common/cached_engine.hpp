#pragma once
// The run cache in front of the embedded engine, as the CLI commands that run jobs use it: every
// DEM run goes through the database at `db_path`, so nothing is simulated twice.
#include <string>

#include "db/cached_evaluator.hpp"
#include "db/database.hpp"

namespace regocal {

class CachedEngine {
 public:
  explicit CachedEngine(const std::string& db_path) : db_(db_path), cached_(db_, engine_) {}
  CachedEngine(const CachedEngine&) = delete;
  CachedEngine& operator=(const CachedEngine&) = delete;

  Evaluator& evaluator() { return cached_; }

 private:
  Database db_;
  EngineEvaluator engine_;
  CachedEvaluator cached_;
};

}  // namespace regocal
