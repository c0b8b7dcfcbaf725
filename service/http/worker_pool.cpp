#include "service/http/worker_pool.hpp"

#include <chrono>
#include <iostream>
#include <sstream>

#include "db/cached_evaluator.hpp"
#include "db/database.hpp"
#include "db/run_store.hpp"
#include "service/common/cached_engine.hpp"
#include "service/http/run_files.hpp"

namespace regocal::http {

namespace {

using Clock = std::chrono::steady_clock;

// Innermost layer: only cache misses reach it, one single-seed config at a time (the cache
// expands replicates and runs a batch's misses one by one). Checks the boundary and the limits,
// gives the engine a partial directory of the run files for its output (moved into place by the
// cache's after_store once the run is stored), then times the engine run for the metrics.
class SimulatingEvaluator final : public Evaluator {
 public:
  SimulatingEvaluator(Evaluator& engine, std::function<void()> boundary, const RequestLimits& limits, Metrics& metrics,
                      const RunFiles& files, std::function<void()> finished)
      : engine_(engine), boundary_(std::move(boundary)), limits_(limits), metrics_(metrics), files_(files), finished_(std::move(finished)) {}

  Evaluation evaluate(const json& config, const RunContext& context) override {
    boundary_();
    const json canonical = canonical_run_form(config);
    check_evaluation_limits(canonical, limits_);
    // The key the cache stores the run under (its canonical form, as CachedEvaluator's default);
    // the directory is not part of the form, so it does not change the key.
    const std::string key = run_key(canonical);
    RunContext c = context;
    c.output_dir = files_.begin(key);
    auto t0 = Clock::now();
    try {
      Evaluation e = engine_.evaluate(config, c);
      metrics_.dem_evaluation(std::chrono::duration<double>(Clock::now() - t0).count(), true);
      finished_();
      return e;
    } catch (...) {
      metrics_.dem_evaluation(std::chrono::duration<double>(Clock::now() - t0).count(), false);
      files_.discard(key);
      throw;
    }
  }

 private:
  Evaluator& engine_;
  std::function<void()> boundary_;
  const RequestLimits& limits_;
  Metrics& metrics_;
  const RunFiles& files_;
  std::function<void()> finished_;
};

// The job's progress as stored: the runner's last report plus `dem_runs_finished`, the DEM runs
// this attempt has simulated, which ticks between the runner's reports (a calibration reports
// when a batch starts and when it ends, and a batch can take hours).
class ProgressSink {
 public:
  ProgressSink(JobStore& jobs, std::int64_t id) : jobs_(jobs), id_(id) {}
  void report(const json& p) {
    std::lock_guard<std::mutex> lock(mutex_);
    last_ = p;
    write();
  }
  void run_finished() {
    std::lock_guard<std::mutex> lock(mutex_);
    ++runs_;
    if (last_.is_object()) write();
  }

 private:
  void write() {
    json p = last_;
    p["dem_runs_finished"] = runs_;
    jobs_.update_progress(id_, p);
  }
  JobStore& jobs_;
  std::int64_t id_;
  std::mutex mutex_;
  json last_;
  long runs_ = 0;
};

// Outermost layer: what the job runner sees. Checks the boundary before every request (so a
// cancel is honoured even when the rest would come from the cache), hands the job's stop flag to
// every run below (the engine checks it each step, the cache while it waits for another's run),
// turns the engine's "cancelled" into JobInterrupted (so the loop does not take it for a failed
// point), and counts hits and misses.
class BoundaryEvaluator final : public Evaluator {
 public:
  BoundaryEvaluator(Evaluator& cached, std::function<void()> boundary, const std::atomic<bool>& stop, Metrics& metrics)
      : cached_(cached), boundary_(std::move(boundary)), stop_(stop), metrics_(metrics) {}

  Evaluation evaluate(const json& config, const RunContext& context) override {
    boundary_();
    Evaluation e = interruptible([&](const RunContext& c) { return cached_.evaluate(config, c); }, context);
    metrics_.cache_lookup(e.cached);
    return e;
  }
  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override {
    boundary_();
    auto es = interruptible([&](const RunContext& c) { return cached_.evaluate_batch(configs, c); }, context);
    for (const auto& e : es) metrics_.cache_lookup(e.cached);
    return es;
  }

 private:
  template <class F>
  auto interruptible(F run, const RunContext& context) -> decltype(run(context)) {
    RunContext c = context;
    c.cancel = &stop_;
    try {
      return run(c);
    } catch (const SimulationError&) {
      if (stop_.load()) boundary_();  // throws the JobInterrupted that says why
      throw;
    }
  }

  Evaluator& cached_;
  std::function<void()> boundary_;
  const std::atomic<bool>& stop_;
  Metrics& metrics_;
};

// "field 'x': message" -> "message": the field is reported separately.
std::string config_error_text(const ConfigError& e) {
  std::string msg = e.what();
  const std::string prefix = "field '" + e.field() + "': ";
  if (!e.field().empty() && msg.rfind(prefix, 0) == 0) return "field '" + e.field() + "': " + msg.substr(prefix.size());
  return msg;
}

}  // namespace

WorkerPool::WorkerPool(WorkerPoolOptions options, Metrics& metrics, std::map<JobKind, JobRunner> runners)
    : options_(std::move(options)), metrics_(metrics), runners_(std::move(runners)) {}

WorkerPool::~WorkerPool() { stop(); }

void WorkerPool::start() {
  for (int i = 0; i < options_.workers; ++i) slots_.push_back(std::make_unique<Slot>());
  for (int i = 0; i < options_.workers; ++i) threads_.emplace_back([this, i] { work(i); });
  watcher_ = std::thread([this] { watch(); });
}

// Raises a running job's stop flag when its cancel was requested (by any process: the request is
// in the database) or it passed its wall-clock limit. Its own connection: the workers' are busy.
void WorkerPool::watch() {
  std::unique_ptr<Database> db;
  while (!stopping_.load()) {
    try {
      if (!db) db = std::make_unique<Database>(options_.db_path);
      JobStore jobs(*db);
      for (auto& slot : slots_) {
        const std::int64_t id = slot->job.load();
        if (id == 0 || slot->stop.load()) continue;
        if (slot->seconds_running() > options_.limits.max_wall_s) {
          slot->raise(StopReason::wall_limit);
          continue;
        }
        auto now = jobs.get(id);
        if (now && now->id == slot->job.load() && (now->cancel_requested || now->state != JobState::running)) slot->raise(StopReason::cancelled);
      }
    } catch (const std::exception& e) {
      std::cerr << "regocal serve: job watcher: " << e.what() << "\n";
      db.reset();
    }
    std::unique_lock<std::mutex> lock(mutex_);
    wake_.wait_for(lock, std::chrono::duration<double>(options_.watch_interval_s), [&] { return stopping_.load(); });
  }
}

void WorkerPool::notify() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++wakeups_;
  }
  wake_.notify_all();
}

void WorkerPool::request_stop() {
  stopping_.store(true);
  for (auto& slot : slots_) slot->raise(StopReason::shutdown);
  wake_.notify_all();
}

void WorkerPool::stop() {
  request_stop();
  for (auto& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
  if (watcher_.joinable()) watcher_.join();
}

void WorkerPool::work(int index) {
  const std::string name = options_.name + "/" + std::to_string(index);
  std::unique_ptr<Database> db;
  EngineEvaluator local_engine;
  // Under mpirun the runs of every job go to the worker ranks (service/common/mpi_farm.hpp).
  Evaluator& engine = engine_or_farm(local_engine);
  const RunFiles files(options_.run_files_dir);
  while (!stopping_.load()) {
    try {
      if (!db) db = std::make_unique<Database>(options_.db_path);
      JobStore jobs(*db);
      std::uint64_t seen;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        seen = wakeups_;
      }
      std::optional<Job> job = jobs.claim_next_queued(name);
      if (!job) {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait_for(lock, std::chrono::duration<double>(options_.idle_poll_s),
                       [&] { return stopping_.load() || wakeups_ != seen; });
        continue;
      }
      const std::int64_t id = job->id;
      Slot& slot = *slots_[static_cast<std::size_t>(index)];
      slot.reason.store(0);
      slot.stop.store(stopping_.load());
      slot.started.store(Clock::now().time_since_epoch().count());
      slot.job.store(id);
      struct SlotGuard {
        Slot& s;
        ~SlotGuard() { s.job.store(0); }
      } slot_guard{slot};
      auto boundary = [&, id] {
        // Cancel first: a job cancelled during shutdown must end cancelled, not requeued.
        auto now = jobs.get(id);
        if (!now || now->cancel_requested || now->state != JobState::running) throw JobInterrupted(false, "cancelled");
        if (slot.reason.load() == static_cast<int>(StopReason::wall_limit)) {
          std::ostringstream limit;
          limit << options_.limits.max_wall_s;
          throw JobInterrupted(false, "stopped after the wall-clock limit of " + limit.str() + " s per request (serve --max-wall-s)", true);
        }
        if (stopping_.load()) throw JobInterrupted(true, "server shutting down");
      };
      ProgressSink progress(jobs, id);
      SimulatingEvaluator simulating(engine, boundary, options_.limits, metrics_, files, [&] { progress.run_finished(); });
      CachedEvaluatorOptions cache_options = cache_options_for(engine);
      cache_options.after_store = [&files](const std::string& key, bool stored) { stored ? files.commit(key) : files.discard(key); };
      CachedEvaluator cached(*db, simulating, cache_options);
      BoundaryEvaluator outer(cached, boundary, slot.stop, metrics_);
      JobContext context{outer, options_.threads_per_job, [&](const json& p) { progress.report(p); }};
      const JobKind kind = job_kind(job->spec);
      try {
        json result = runners_.at(kind)(*job, context);
        if (!jobs.mark_succeeded(id, result)) jobs.mark_cancelled(id);  // cancelled meanwhile: say so
      } catch (const JobInterrupted& e) {
        // Shutdown: the job stays 'running'; the server requeues it after every worker stopped.
        if (e.wall_limit()) jobs.mark_failed(id, e.what());
        else if (!e.shutdown()) jobs.mark_cancelled(id);
      } catch (const ConfigError& e) {
        jobs.mark_failed(id, "invalid input: " + config_error_text(e));
      } catch (const SimulationError& e) {
        jobs.mark_failed(id, std::string("simulation stopped: ") + e.what());
      } catch (const std::exception& e) {
        // Internal details (SQL, file names) go to the server log, not to clients.
        std::cerr << "regocal serve: job " << id << " failed: " << e.what() << "\n";
        jobs.mark_failed(id, "internal error while running the job (see the server log)");
      }
    } catch (const std::exception& e) {
      // The database was unavailable (locked past the busy timeout, disk full): retry later.
      std::cerr << "regocal serve: worker " << name << ": " << e.what() << "\n";
      db.reset();
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait_for(lock, std::chrono::seconds(1), [&] { return stopping_.load(); });
    }
  }
}

}  // namespace regocal::http
