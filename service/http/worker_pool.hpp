#pragma once
// Job workers: threads that claim queued jobs from the SQLite queue (JobStore::claim_next_queued,
// atomic, so threads and processes never share a job) and run them through the run cache
// (CachedEvaluator over the embedded engine). Each worker has its own database connection.
//
// Stopping a job: before every evaluation (cached or not) a worker checks whether the job's cancel
// was requested (in the database, so any process may request it) and whether the pool is stopping.
// Runs in flight are stopped too: a watcher thread polls the running jobs' cancel requests and
// their wall-clock limit, and raises the run's stop flag (RunContext::cancel), which the engine
// checks at every step; stop() raises every flag at once. An interrupted run is not stored (the
// runs finished before it are), so after a shutdown only that evaluation is repeated. A cancelled
// job is marked cancelled, one over its wall-clock limit failed; on stop the job is left 'running'
// for stop()'s caller to requeue.
#include <atomic>
#include <chrono>
#include <memory>
#include <condition_variable>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "service/http/jobs.hpp"
#include "service/http/limits.hpp"
#include "service/http/metrics.hpp"

namespace regocal::http {

struct WorkerPoolOptions {
  std::string db_path;
  int workers = 1;
  int threads_per_job = 1;     // engine threads of one evaluation
  double idle_poll_s = 0.5;    // an idle worker looks at the queue this often (notify() wakes it early)
  double watch_interval_s = 0.2;  // how often running jobs' cancel requests and wall-clock limits are checked
  RequestLimits limits;
  std::string name;            // worker names are "<name>/<index>"
  // Where the engine files of every run the workers simulate are kept (RunFiles: <dir>/<key>/);
  // empty = none are kept.
  std::string run_files_dir;
};

class WorkerPool {
 public:
  WorkerPool(WorkerPoolOptions options, Metrics& metrics, std::map<JobKind, JobRunner> runners);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  void start();
  void notify();  // a job was queued
  // Stops claiming and raises the stop flag of every run in flight (they end at their next step),
  // without waiting. Idempotent.
  void request_stop();
  // request_stop(), then joins the workers. Idempotent.
  void stop();
  bool stopping() const { return stopping_.load(); }

  // Why a worker's current job must stop (set by the watcher or stop()).
  enum class StopReason : int { none = 0, cancelled, shutdown, wall_limit };
  struct Slot {
    std::atomic<std::int64_t> job{0};         // the job the worker runs; 0 = idle
    std::atomic<bool> stop{false};            // the engine's cancel flag for this job's runs
    std::atomic<int> reason{0};               // StopReason
    // When the job started (steady clock, ns): atomic, as the watcher reads it while the worker
    // moves on to its next job.
    std::atomic<std::chrono::steady_clock::rep> started{0};
    double seconds_running() const {
      const auto now = std::chrono::steady_clock::now().time_since_epoch().count();
      return std::chrono::duration<double>(std::chrono::steady_clock::duration(now - started.load())).count();
    }
    void raise(StopReason r) {
      int none = 0;
      reason.compare_exchange_strong(none, static_cast<int>(r));  // the first reason wins
      stop.store(true);
    }
  };

 private:
  void work(int index);
  void watch();

  WorkerPoolOptions options_;
  Metrics& metrics_;
  std::map<JobKind, JobRunner> runners_;
  std::atomic<bool> stopping_{false};
  std::mutex mutex_;
  std::condition_variable wake_;
  std::uint64_t wakeups_ = 0;
  std::vector<std::thread> threads_;
  std::vector<std::unique_ptr<Slot>> slots_;  // one per worker
  std::thread watcher_;
};

}  // namespace regocal::http
