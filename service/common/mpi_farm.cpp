// Rank 0's side of the MPI evaluation farm (service/common/mpi_farm.hpp): a queue of single-seed
// runs, one thread that owns every MPI call (sends runs to idle ranks, takes results and beats,
// gives up on silent ranks), and the callers, who wait for their runs on a condition variable.
#include "service/common/mpi_farm.hpp"

#include <cstdlib>
#include <iostream>
#include <stdexcept>

#include "engine/evaluator/replicates.hpp"

#ifdef REGOCAL_WITH_MPI

#include <sched.h>

#include <algorithm>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>

#include "engine/evaluator/concurrency.hpp"
#include "service/common/mpi_protocol.hpp"

namespace regocal {

namespace farm {
int worker_loop(int threads, double liveness_timeout_s);  // mpi_worker.cpp
}  // namespace farm

using farm::now_s;

namespace {

// One single-seed run somebody is waiting for.
struct FarmRun {
  enum class State { queued, running, done, local };
  json config;
  std::string output_dir;
  std::int64_t id = 0;
  State state = State::queued;
  std::vector<int> tried;  // ranks it was sent to, in order
  std::string history;     // what went wrong on earlier ranks, for the final message
  bool cancel = false, cancel_sent = false;
  json reply;  // when done: {ok, result} or {ok: false, kind, field, message}
  std::deque<Progress> progress;
};
using RunPtr = std::shared_ptr<FarmRun>;

struct WorkerRank {
  enum class State { idle, busy, lost };
  State state = State::idle;
  double last_heard_s = 0.0;
  RunPtr run;
  long pid = 0;
  std::string host = "?";
  int threads = 0;
};

// A run's label in the farm's reports: experiment and seed.
std::string run_label(const json& config) {
  return config.value("experiment", std::string("run")) + " seed " + (config.contains("seed") ? config["seed"].dump() : std::string("1"));
}

[[noreturn]] void rethrow_reply(const json& reply) {
  const std::string kind = reply.value("kind", "error"), message = reply.value("message", "");
  if (kind == "config") throw ConfigError(reply.value("field", ""), message);
  if (kind == "blow_up") throw BlowUpError(message);
  if (kind == "error") throw std::runtime_error(message);
  throw SimulationError(message);  // simulation, cancelled, lost
}

}  // namespace

struct MpiFarmEvaluator::Impl {
  Impl(int world_size, double timeout_s) : ranks(static_cast<std::size_t>(world_size)), liveness_timeout_s(timeout_s) {
    const double t = now_s();
    for (auto& r : ranks) r.last_heard_s = t;
    thread = std::thread([this] { loop(); });
  }

  std::mutex mutex;                // guards everything below but `out` (the farm thread's alone)
  std::condition_variable changed;  // a run changed state or has progress
  std::vector<WorkerRank> ranks;    // index = MPI rank; 0 is rank 0 itself, never used
  std::deque<RunPtr> queue;
  std::int64_t next_id = 1;
  const double liveness_timeout_s;
  bool stopping = false;
  std::function<void(const FarmStatus&)> listener;
  EngineEvaluator local;  // runs the rest when no worker is left
  farm::Outbox out;
  std::thread thread;

  FarmStatus status_locked() const {
    FarmStatus s;
    for (std::size_t r = 1; r < ranks.size(); ++r) {
      (ranks[r].state == WorkerRank::State::busy ? s.busy : ranks[r].state == WorkerRank::State::idle ? s.idle : s.lost)++;
    }
    return s;
  }

  bool any_live_rank() const {
    for (std::size_t r = 1; r < ranks.size(); ++r)
      if (ranks[r].state != WorkerRank::State::lost) return true;
    return false;
  }

  // An idle rank the run has not been tried on; one it was tried on only when no other rank lives.
  int pick_rank(const FarmRun& run) const {
    int tried_idle = -1;
    bool other_live = false;
    for (int r = 1; r < static_cast<int>(ranks.size()); ++r) {
      const auto& w = ranks[static_cast<std::size_t>(r)];
      const bool tried = std::find(run.tried.begin(), run.tried.end(), r) != run.tried.end();
      if (w.state == WorkerRank::State::lost) continue;
      if (!tried) other_live = true;
      if (w.state != WorkerRank::State::idle) continue;
      if (!tried) return r;
      tried_idle = r;
    }
    return other_live ? -1 : tried_idle;
  }

  void finish(const RunPtr& run, json reply) {
    run->state = FarmRun::State::done;
    run->reply = std::move(reply);
  }

  // A run whose rank failed it or was lost: once more on another rank, or done with every message.
  void retry_or_fail(const RunPtr& run, int rank, const std::string& what, const std::string& kind) {
    const std::string where = "rank " + std::to_string(rank) + " (" + ranks[static_cast<std::size_t>(rank)].host + ")";
    run->history += (run->history.empty() ? "" : "; then ") + where + ": " + what;
    if (run->tried.size() < 2 && !run->cancel) {
      std::cerr << "\nfarm: " << run_label(run->config) << " failed on " << where << ": " << what << "; retrying once on another rank\n";
      run->state = FarmRun::State::queued;
      queue.push_front(run);
      return;
    }
    finish(run, {{"ok", false}, {"kind", kind}, {"message", run->history}});
  }

  // Sends queued runs to idle ranks and passes on cancels. With no live rank, hands the queue back
  // to its callers to run here. Returns whether anything changed.
  bool dispatch() {
    bool changed_any = false;
    if (!any_live_rank()) {
      for (auto& run : queue) run->state = FarmRun::State::local;
      changed_any = !queue.empty();
      queue.clear();
      return changed_any;
    }
    for (auto it = queue.begin(); it != queue.end();) {
      const RunPtr run = *it;
      if (run->cancel) {
        finish(run, {{"ok", false}, {"kind", "cancelled"}, {"message", "cancelled before it started"}});
        it = queue.erase(it);
        changed_any = true;
        continue;
      }
      const int r = pick_rank(*run);
      if (r < 0) {
        ++it;
        continue;
      }
      auto& w = ranks[static_cast<std::size_t>(r)];
      out.send(r, farm::kTagRun, {{"run_id", run->id}, {"config", run->config}, {"output_dir", run->output_dir}});
      w.state = WorkerRank::State::busy;
      w.run = run;
      run->state = FarmRun::State::running;
      run->tried.push_back(r);
      it = queue.erase(it);
      changed_any = true;
    }
    for (std::size_t r = 1; r < ranks.size(); ++r) {
      auto& w = ranks[r];
      if (w.state == WorkerRank::State::busy && w.run->cancel && !w.run->cancel_sent) {
        out.send(static_cast<int>(r), farm::kTagCancel, {{"run_id", w.run->id}});
        w.run->cancel_sent = true;
      }
    }
    return changed_any;
  }

  // A message from a worker. Returns whether a rank or run changed state.
  bool handle(const farm::Message& m) {
    if (m.source <= 0 || m.source >= static_cast<int>(ranks.size())) return false;
    auto& w = ranks[static_cast<std::size_t>(m.source)];
    w.last_heard_s = now_s();
    const std::int64_t run_id = m.body.value("run_id", std::int64_t{-1});
    if (m.tag == farm::kTagHello) {
      w.pid = m.body.value("pid", 0L);
      w.host = m.body.value("host", "?");
      w.threads = m.body.value("threads", 0);
      std::cerr << "farm: rank " << m.source << " ready (pid " << w.pid << " on " << w.host << ", " << w.threads << " thread"
                << (w.threads == 1 ? "" : "s") << " per run)\n";
      return false;
    }
    if (w.state == WorkerRank::State::lost) {
      // A rank given up on that still lives (it was only slow): back in the farm once it is idle;
      // the run it had went elsewhere, so a late result of it is dropped.
      if (m.tag != farm::kTagBeat || run_id != -1) return false;
      std::cerr << "\nfarm: rank " << m.source << " answers again; it takes runs again\n";
      w.state = WorkerRank::State::idle;
      return true;
    }
    if (w.state != WorkerRank::State::busy || !w.run || w.run->id != run_id) return false;
    if (m.tag == farm::kTagBeat) {
      if (m.body.contains("progress")) {
        const json& p = m.body["progress"];
        w.run->progress.push_back(Progress{p.value("stage", ""), p.value("fraction", 0.0), p.value("message", "")});
        changed.notify_all();
      }
      return false;
    }
    if (m.tag != farm::kTagResult) return false;
    RunPtr run = std::move(w.run);
    w.state = WorkerRank::State::idle;
    const std::string kind = m.body.value("kind", "error");
    // A bad config or a cancelled run fails the same anywhere: no retry.
    if (m.body.value("ok", false) || kind == "config" || run->cancel) {
      finish(run, m.body);
    } else {
      retry_or_fail(run, m.source, m.body.value("message", ""), kind);
    }
    return true;
  }

  // Gives up on ranks silent for longer than the liveness timeout (killed, node gone, hung).
  bool check_liveness() {
    bool changed_any = false;
    const double t = now_s();
    for (std::size_t r = 1; r < ranks.size(); ++r) {
      auto& w = ranks[r];
      if (w.state == WorkerRank::State::lost || t - w.last_heard_s <= liveness_timeout_s) continue;
      std::cerr << "\nfarm: rank " << r << " (pid " << w.pid << " on " << w.host << ") silent for " << static_cast<int>(t - w.last_heard_s)
                << " s: lost" << (w.run ? " while running " + run_label(w.run->config) : std::string()) << "\n";
      w.state = WorkerRank::State::lost;
      if (w.run) retry_or_fail(std::move(w.run), static_cast<int>(r), "the rank died or stopped answering", "lost");
      w.run.reset();
      changed_any = true;
    }
    return changed_any;
  }

  void loop() {
    double last_ping = 0.0;
    std::unique_lock<std::mutex> lock(mutex);
    while (!stopping) {
      bool changed_any = dispatch();
      lock.unlock();
      std::vector<farm::Message> inbox;
      while (auto m = farm::receive(MPI_ANY_SOURCE)) inbox.push_back(std::move(*m));
      lock.lock();
      for (const auto& m : inbox) changed_any = handle(m) || changed_any;
      changed_any = check_liveness() || changed_any;
      if (now_s() - last_ping >= farm::kBeatInterval_s) {
        for (std::size_t r = 1; r < ranks.size(); ++r)
          if (ranks[r].state != WorkerRank::State::lost) out.send(static_cast<int>(r), farm::kTagPing, json::object());
        last_ping = now_s();
      }
      out.progress();
      if (changed_any) {
        changed.notify_all();
        if (listener) listener(status_locked());
      }
      lock.unlock();
      std::this_thread::sleep_for(std::chrono::milliseconds(inbox.empty() && !changed_any ? 5 : 0));
      lock.lock();
    }
  }

  // Tells every rank to leave its loop (lost ones too: a slow rank must not wait for ever), then
  // waits a little for the sends to go out.
  // A rank lost during the job: MPI_Finalize would wait for it for ever (it does on Open MPI 4.1:
  // seen in CI), so the surviving ranks are told to leave without it.
  bool lost_any() {
    std::lock_guard<std::mutex> g(mutex);
    for (std::size_t r = 1; r < ranks.size(); ++r) {
      if (ranks[r].state == WorkerRank::State::lost) return true;
    }
    return false;
  }

  // Returns whether the ranks may call MPI_Finalize (no rank was lost).
  bool stop() {
    {
      std::lock_guard<std::mutex> g(mutex);
      stopping = true;
    }
    thread.join();
    const bool finalize = !lost_any();
    const json stop_body = {{"finalize", finalize}};
    for (std::size_t r = 1; r < ranks.size(); ++r) out.send(static_cast<int>(r), farm::kTagStop, stop_body);
    // Sends to lost ranks may never complete; only the live ranks' stops are waited for.
    for (int i = 0; i < 500; ++i) {
      out.progress();
      bool live_pending = false;
      for (std::size_t r = 1; r < ranks.size(); ++r)
        live_pending = live_pending || (ranks[r].state != WorkerRank::State::lost && out.pending_for(static_cast<int>(r)));
      if (!live_pending) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return finalize;
  }

  RunPtr submit(const json& config, const std::string& output_dir) {
    auto run = std::make_shared<FarmRun>();
    run->config = config;
    run->output_dir = output_dir;
    std::lock_guard<std::mutex> g(mutex);
    run->id = next_id++;
    queue.push_back(run);
    return run;
  }

  // Blocks until `run` is back, passing its progress on in the caller's thread.
  Evaluation wait_for(const RunPtr& run, const RunContext& context) {
    std::unique_lock<std::mutex> lock(mutex);
    for (;;) {
      while (!run->progress.empty()) {
        const Progress p = run->progress.front();
        run->progress.pop_front();
        lock.unlock();
        if (context.progress) context.progress(p);
        lock.lock();
      }
      if (run->state == FarmRun::State::done) break;
      if (run->state == FarmRun::State::local) {
        lock.unlock();
        RunContext here = context;
        here.output_dir = run->output_dir;
        return local.evaluate(run->config, here);
      }
      if (context.cancel && context.cancel->load()) run->cancel = true;
      changed.wait_for(lock, std::chrono::milliseconds(100));
    }
    if (!run->reply.value("ok", false)) rethrow_reply(run->reply);
    Evaluation e;
    e.result = run->reply.at("result");
    return e;
  }
};

MpiFarmEvaluator::MpiFarmEvaluator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MpiFarmEvaluator::~MpiFarmEvaluator() = default;

Evaluation MpiFarmEvaluator::evaluate(const json& config, const RunContext& context) {
  if (has_replicates(config)) return evaluate_batch({config}, context).front();
  return impl_->wait_for(impl_->submit(config, context.output_dir), context);
}

std::vector<Evaluation> MpiFarmEvaluator::evaluate_batch(const std::vector<json>& configs, const RunContext& context) {
  return evaluate_with_replicates(configs, context, [this](const std::vector<json>& singles, const RunContext& c) {
    const std::vector<std::string> dirs = batch_output_dirs(singles, c.output_dir);
    std::vector<RunPtr> runs;
    for (std::size_t i = 0; i < singles.size(); ++i) runs.push_back(impl_->submit(singles[i], dirs[i]));
    const RunContext shared = shared_context(c, c.threads);  // progress from several runs, one at a time
    std::vector<Evaluation> out(singles.size());
    std::exception_ptr first_error;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      try {
        out[i] = impl_->wait_for(runs[i], shared);
      } catch (...) {
        if (!first_error) first_error = std::current_exception();
      }
    }
    if (first_error) std::rethrow_exception(first_error);
    return out;
  });
}

int MpiFarmEvaluator::worker_ranks() const { return static_cast<int>(impl_->ranks.size()) - 1; }

FarmStatus MpiFarmEvaluator::status() const {
  std::lock_guard<std::mutex> g(impl_->mutex);
  return impl_->status_locked();
}

void MpiFarmEvaluator::set_status_listener(std::function<void(const FarmStatus&)> listener) {
  std::lock_guard<std::mutex> g(impl_->mutex);
  impl_->listener = std::move(listener);
}

namespace {

std::unique_ptr<MpiFarmEvaluator> the_farm;
int worker_threads = 1;
double liveness_timeout_s = farm::kDefaultLivenessTimeout_s;

// The liveness timeout from REGOCAL_FARM_LIVENESS_S (seconds, 2..3600; default 30): how long rank
// 0 waits for a silent worker before it retries its run elsewhere. < 0 when the value is bad.
double liveness_timeout_from_env() {
  const char* v = std::getenv("REGOCAL_FARM_LIVENESS_S");
  if (!v) return farm::kDefaultLivenessTimeout_s;
  char* end = nullptr;
  const double s = std::strtod(v, &end);
  if (end == v || *end != '\0' || !(s >= 2.0 && s <= 3600.0)) {
    std::cerr << "regocal: REGOCAL_FARM_LIVENESS_S must be a number of seconds in [2, 3600], got '" << v << "'\n";
    return -1.0;
  }
  return s;
}

// A worker's share of its node: the cores it may run on over the worker ranks on the node (rank 0
// waits most of the time and is not counted). Results do not depend on it (docs/engine.md).
int node_share_threads(int rank) {
  MPI_Comm node;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank, MPI_INFO_NULL, &node);
  int local_size = 1, has_rank0 = rank == 0 ? 1 : 0, rank0_here = 0;
  MPI_Comm_size(node, &local_size);
  MPI_Allreduce(&has_rank0, &rank0_here, 1, MPI_INT, MPI_SUM, node);
  MPI_Comm_free(&node);
  cpu_set_t set;
  CPU_ZERO(&set);
  const int cpus = sched_getaffinity(0, sizeof set, &set) == 0 ? CPU_COUNT(&set) : 1;
  return std::max(1, cpus / std::max(1, local_size - rank0_here));
}

}  // namespace

MpiFarmEvaluator* mpi_farm() { return the_farm.get(); }

MpiSession::MpiSession(int& argc, char**& argv) {
  // Only a process started by a launcher initializes MPI: a plain `regocal ...` stays as it was
  // (Open MPI's singleton start forks a daemon).
  if (!std::getenv("OMPI_COMM_WORLD_SIZE") && !std::getenv("PMIX_RANK") && !std::getenv("PMI_RANK")) return;
  int provided = 0;
  // The farm's thread makes rank 0's MPI calls, main() its first and last: calls from two threads,
  // never at once.
  MPI_Init_thread(&argc, &argv, MPI_THREAD_SERIALIZED, &provided);
  active_ = true;
  if (provided < MPI_THREAD_SERIALIZED) {
    std::cerr << "regocal: the MPI library gives thread level " << provided << ", the farm needs MPI_THREAD_SERIALIZED\n";
    MPI_Abort(MPI_COMM_WORLD, 2);
  }
  // A lost rank must not end the job: errors come back as codes (mpi_protocol.hpp's helpers treat
  // a failed call as "no message" / "not sent yet").
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  if (size < 2) return;
  double timeout_s = rank == 0 ? liveness_timeout_from_env() : 0.0;
  MPI_Bcast(&timeout_s, 1, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  if (timeout_s < 0) {
    MPI_Finalize();
    std::exit(2);
  }
  liveness_timeout_s = timeout_s;
  worker_threads = node_share_threads(rank);
  worker_ = rank > 0;
  if (!worker_) the_farm = std::make_unique<MpiFarmEvaluator>(std::make_unique<MpiFarmEvaluator::Impl>(size, timeout_s));
}

MpiSession::~MpiSession() {
  if (!active_) return;
  bool finalize = true;
  if (the_farm) {
    finalize = the_farm->impl_->stop();
    the_farm.reset();
  }
  if (finalize) {
    MPI_Finalize();
  } else {
    std::cerr << "regocal: a worker rank was lost; leaving without MPI_Finalize (it would wait for the lost rank)\n";
  }
}

int MpiSession::run_worker() { return farm::worker_loop(worker_threads, liveness_timeout_s); }

}  // namespace regocal

#else  // no MPI in this build: the session is inert and there is never a farm

namespace regocal {

struct MpiFarmEvaluator::Impl {};
MpiFarmEvaluator::MpiFarmEvaluator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MpiFarmEvaluator::~MpiFarmEvaluator() = default;
Evaluation MpiFarmEvaluator::evaluate(const json&, const RunContext&) { throw std::logic_error("no MPI farm in this build"); }
std::vector<Evaluation> MpiFarmEvaluator::evaluate_batch(const std::vector<json>&, const RunContext&) {
  throw std::logic_error("no MPI farm in this build");
}
int MpiFarmEvaluator::worker_ranks() const { return 0; }
FarmStatus MpiFarmEvaluator::status() const { return {}; }
void MpiFarmEvaluator::set_status_listener(std::function<void(const FarmStatus&)>) {}

MpiFarmEvaluator* mpi_farm() { return nullptr; }

MpiSession::MpiSession(int&, char**&) {
  const char* size = std::getenv("OMPI_COMM_WORLD_SIZE");
  if (!size) size = std::getenv("PMI_SIZE");
  if (size && std::atoi(size) > 1) {
    // Every rank would run the whole command, all writing the same database.
    std::cerr << "regocal: started with " << size << " MPI ranks, but this build has no MPI (install libopenmpi-dev and "
              << "reconfigure; docs/scale_out.md)\n";
    std::exit(2);
  }
}

MpiSession::~MpiSession() = default;

int MpiSession::run_worker() { return 0; }

}  // namespace regocal

#endif  // REGOCAL_WITH_MPI

namespace regocal {

std::string farm_status_text(const FarmStatus& s) {
  return "ranks " + std::to_string(s.busy) + " busy, " + std::to_string(s.idle) + " idle" +
         (s.lost > 0 ? ", " + std::to_string(s.lost) + " lost" : std::string());
}

}  // namespace regocal
