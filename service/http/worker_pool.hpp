#pragma once
// Job workers: threads that claim queued jobs from the SQLite queue (JobStore::claim_next_queued,
// atomic, so threads and processes never share a job) and run them through the run cache
// (CachedEvaluator over the embedded engine). Each worker has its own database connection.
//
// Evaluation boundaries: before every evaluation (cached or not) a worker checks whether the job's
// cancel was requested (in the database, so any process may request it) and whether the pool is
// stopping. A cancelled job is marked cancelled; on stop the job is left 'running' for stop()'s
// caller to requeue. The evaluation in flight always finishes and is committed to the cache.
#include <atomic>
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
  RequestLimits limits;
  std::string name;            // worker names are "<name>/<index>"
};

class WorkerPool {
 public:
  WorkerPool(WorkerPoolOptions options, Metrics& metrics, std::map<JobKind, JobRunner> runners);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  void start();
  void notify();  // a job was queued
  // Stops claiming, lets every evaluation in flight finish, interrupts the jobs at their next
  // boundary and joins the workers. Idempotent.
  void stop();
  bool stopping() const { return stopping_.load(); }

 private:
  void work(int index);

  WorkerPoolOptions options_;
  Metrics& metrics_;
  std::map<JobKind, JobRunner> runners_;
  std::atomic<bool> stopping_{false};
  std::mutex mutex_;
  std::condition_variable wake_;
  std::uint64_t wakeups_ = 0;
  std::vector<std::thread> threads_;
};

}  // namespace regocal::http
