// The worker loop of ranks 1..N-1 (service/common/mpi_farm.hpp) and the farm's message helpers
// (service/common/mpi_protocol.hpp). Only MPI calls from the loop's own thread: the run itself goes
// on in a second thread, so the worker keeps beating and can take a cancel while it computes.
#ifdef REGOCAL_WITH_MPI

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <mutex>
#include <thread>

#include "service/common/mpi_farm.hpp"
#include "service/common/mpi_protocol.hpp"

namespace regocal::farm {

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

void Outbox::send(int dest, int tag, const json& body) {
  Pending p{dest, std::make_unique<std::string>(body.dump()), MPI_REQUEST_NULL};
  MPI_Isend(p.text->data(), static_cast<int>(p.text->size()), MPI_CHAR, dest, tag, MPI_COMM_WORLD, &p.request);
  pending_.push_back(std::move(p));
}

void Outbox::progress() {
  std::vector<Pending> still;
  for (auto& p : pending_) {
    int done = 0;
    // A send to a lost rank may report an error (MPI_ERRORS_RETURN) or never complete; either way
    // there is nothing more to do for it than to keep its text alive while MPI might read it.
    if (MPI_Test(&p.request, &done, MPI_STATUS_IGNORE) != MPI_SUCCESS || !done) still.push_back(std::move(p));
  }
  pending_ = std::move(still);
}

bool Outbox::empty() {
  progress();
  return pending_.empty();
}

bool Outbox::pending_for(int dest) const {
  return std::any_of(pending_.begin(), pending_.end(), [dest](const Pending& p) { return p.dest == dest; });
}

std::optional<Message> receive(int source) {
  int flag = 0;
  MPI_Status status;
  if (MPI_Iprobe(source, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &status) != MPI_SUCCESS || !flag) return std::nullopt;
  int count = 0;
  MPI_Get_count(&status, MPI_CHAR, &count);
  std::string text(static_cast<std::size_t>(count), '\0');
  MPI_Recv(text.data(), count, MPI_CHAR, status.MPI_SOURCE, status.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  Message m;
  m.source = status.MPI_SOURCE;
  m.tag = status.MPI_TAG;
  m.body = text.empty() ? json::object() : json::parse(text);
  return m;
}

namespace {

// The run a worker is doing, shared between the loop and the run's thread.
struct RunSlot {
  std::int64_t run_id = -1;
  std::thread thread;
  std::atomic<bool> done{false};
  std::atomic<bool> cancel{false};
  json reply;  // written by the run's thread before `done`
  std::mutex progress_mutex;
  std::optional<Progress> progress;  // the latest, not yet sent
};

json failure(std::int64_t run_id, const char* kind, const std::string& field, const std::string& message) {
  return {{"run_id", run_id}, {"ok", false}, {"kind", kind}, {"field", field}, {"message", message}};
}

// Runs one config with the embedded engine, as a single process would (the same blow-up retries).
void run_one(RunSlot& slot, const json& config, const std::string& output_dir, int threads) {
  RunContext ctx;
  ctx.threads = threads;
  ctx.output_dir = output_dir;
  ctx.cancel = &slot.cancel;
  ctx.progress = [&slot](const Progress& p) {
    std::lock_guard<std::mutex> g(slot.progress_mutex);
    slot.progress = p;
  };
  try {
    EngineEvaluator engine;
    slot.reply = {{"run_id", slot.run_id}, {"ok", true}, {"result", engine.evaluate(config, ctx).result}};
  } catch (const ConfigError& e) {
    // what() is "field 'f': message"; rank 0 rebuilds the ConfigError from field and message.
    std::string m = e.what();
    const std::string prefix = "field '" + e.field() + "': ";
    if (!e.field().empty() && m.rfind(prefix, 0) == 0) m = m.substr(prefix.size());
    slot.reply = failure(slot.run_id, "config", e.field(), m);
  } catch (const BlowUpError& e) {
    slot.reply = failure(slot.run_id, "blow_up", "", e.what());
  } catch (const SimulationError& e) {
    slot.reply = failure(slot.run_id, "simulation", "", e.what());
  } catch (const std::exception& e) {
    slot.reply = failure(slot.run_id, "error", "", e.what());
  }
  slot.done = true;
}

std::string host_name() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "?";
  return buf;
}

json beat_of(RunSlot* slot) {
  json beat = {{"run_id", slot ? slot->run_id : -1}};
  if (!slot) return beat;
  std::lock_guard<std::mutex> g(slot->progress_mutex);
  if (slot->progress) {
    beat["progress"] = {{"stage", slot->progress->stage}, {"fraction", slot->progress->fraction}, {"message", slot->progress->message}};
    slot->progress.reset();
  }
  return beat;
}

}  // namespace

// Returns when rank 0 says stop. Ends the process if rank 0 falls silent for the liveness timeout
// (it died: nobody will ever read this rank's results, and MPI_Finalize would wait for it forever;
// rank 0 pings from a thread that does nothing else that takes long).
int worker_loop(int threads, double liveness_timeout_s) {
  // mpirun passes a SIGTERM or SIGINT on to every rank. Rank 0 decides what a stop means (serve
  // finishes the runs in flight, which are here); a worker leaves when rank 0 says so or falls silent.
  std::signal(SIGTERM, SIG_IGN);
  std::signal(SIGINT, SIG_IGN);
  Outbox out;
  out.send(0, kTagHello, {{"pid", static_cast<long>(getpid())}, {"host", host_name()}, {"threads", threads}});
  std::unique_ptr<RunSlot> slot;
  double last_heard = now_s(), last_beat = 0.0;
  bool stop = false, finalize = true;
  while (!stop) {
    while (auto m = receive(0)) {
      last_heard = now_s();
      if (m->tag == kTagRun && slot) {
        // Rank 0 sends a run only to an idle rank; should one come anyway, it fails, not vanishes.
        out.send(0, kTagResult, failure(m->body.value("run_id", std::int64_t{-1}), "error", "", "worker was busy with another run"));
      } else if (m->tag == kTagRun) {
        slot = std::make_unique<RunSlot>();
        slot->run_id = m->body.at("run_id").get<std::int64_t>();
        slot->thread = std::thread(run_one, std::ref(*slot), m->body.at("config"), m->body.value("output_dir", ""), threads);
      } else if (m->tag == kTagCancel && slot && m->body.value("run_id", std::int64_t{-2}) == slot->run_id) {
        slot->cancel = true;
      } else if (m->tag == kTagStop) {
        stop = true;
        finalize = m->body.value("finalize", true);
      }
    }
    if (slot && slot->done) {
      slot->thread.join();
      out.send(0, kTagResult, slot->reply);
      slot.reset();
    }
    const double t = now_s();
    if (t - last_beat >= kBeatInterval_s) {
      out.send(0, kTagBeat, beat_of(slot.get()));
      last_beat = t;
    }
    if (t - last_heard > liveness_timeout_s) {
      std::cerr << "regocal worker: rank 0 silent for " << t - last_heard << " s; leaving\n";
      std::_Exit(1);
    }
    out.progress();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (slot) {
    slot->cancel = true;
    slot->thread.join();
  }
  for (int i = 0; i < 500 && !out.empty(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  if (!finalize) {  // a rank was lost: MPI_Finalize would wait for it (rank 0 says so in the stop)
    std::fflush(nullptr);
    std::_Exit(0);
  }
  return 0;
}

}  // namespace regocal::farm

#endif  // REGOCAL_WITH_MPI
