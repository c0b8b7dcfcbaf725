#pragma once
// The MPI evaluation farm (docs/scale_out.md). Under `mpirun -np N regocal calibrate|diagnose|sweep|serve`
// rank 0 runs the command as a single process would and is the only process that opens the SQLite
// database; ranks 1..N-1 run a worker loop (mpi_worker.cpp): receive one single-seed config,
// evaluate it with the embedded engine (EngineEvaluator), send back the result or the failure.
//
// The farm is an Evaluator, placed inside the run cache (CachedEvaluator -> MpiFarmEvaluator), so
// a run the cache holds is never sent, and every result is stored once, by rank 0. Each run is
// deterministic given its config (seed included) and results do not depend on the thread count
// (docs/engine.md), so a result does not depend on which rank ran it or how many threads it had.
//
// Failures: a worker that stops answering (no heartbeat for `liveness_timeout_s`, e.g. killed)
// is reported on stderr and never used again; its run, like a run that failed on a worker, is
// retried once on another rank. A run that fails twice fails its point, as a single process
// would. With no worker left, rank 0 runs the rest itself. Plain mpirun ends every rank when one
// dies: start with `mpirun --enable-recovery --mca orte_abort_on_non_zero_status 0` (Open MPI 4.1)
// for the job to survive a lost rank.
//
// Built without MPI (no libopenmpi-dev at configure time) the session is inert, mpi_farm() is
// null, and a launch with more than one rank is refused.
#include <functional>
#include <memory>
#include <string>

#include "engine/evaluator/evaluator.hpp"

namespace regocal {

struct FarmStatus {
  int busy = 0;  // worker ranks running a run now
  int idle = 0;  // worker ranks waiting for one
  int lost = 0;  // worker ranks that died or stopped answering
};

// "ranks 2 busy, 1 idle" (", 1 lost" when one was): the progress lines' words for a status.
std::string farm_status_text(const FarmStatus& s);

class MpiFarmEvaluator final : public Evaluator {
 public:
  // Thread-safe: several callers (the run cache's batch workers, the server's job threads) may
  // wait on runs at once; each call blocks until its run has come back. A replicate config is
  // expanded into its seeds, which spread over the ranks like any batch.
  Evaluation evaluate(const json& config, const RunContext& context) override;
  // Spreads the batch's single-seed runs over the idle ranks; the first failure is rethrown after
  // every run of the batch has come back (as EngineEvaluator::evaluate_batch does).
  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override;

  int worker_ranks() const;  // ranks 1..N-1 at the start, lost ones included
  FarmStatus status() const;
  // Called (from the farm's thread) after every change of status; must be quick and not throw.
  void set_status_listener(std::function<void(const FarmStatus&)> listener);

  struct Impl;
  explicit MpiFarmEvaluator(std::unique_ptr<Impl> impl);
  ~MpiFarmEvaluator() override;

 private:
  friend class MpiSession;  // stops the farm before MPI_Finalize
  std::unique_ptr<Impl> impl_;
};

// The farm of this process: non-null on rank 0 of an MPI launch with at least two ranks.
MpiFarmEvaluator* mpi_farm();

// Owns MPI for the life of main(). Under mpirun/srun it initializes MPI and, on rank 0, starts the
// farm; on other ranks run_worker() is the whole program. Destroyed on rank 0, it stops the workers
// and finalizes MPI, however the command ended.
class MpiSession {
 public:
  MpiSession(int& argc, char**& argv);
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  bool is_worker() const { return worker_; }
  int run_worker();  // the worker loop; returns the process's exit code

 private:
  bool active_ = false;  // MPI was initialized here
  bool worker_ = false;
};

}  // namespace regocal
