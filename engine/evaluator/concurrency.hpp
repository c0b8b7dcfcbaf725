#pragma once
// Running independent DEM runs side by side. Results do not depend on the thread count
// (docs/engine.md), so a batch may run as several single-thread runs at once or one after the
// other with all threads: whichever keeps the cores busy. A run of a few thousand grains gains
// little from a second thread (1.25-1.4x, docs/benchmarks.md), two runs side by side gain ~2x.
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "engine/evaluator/evaluator.hpp"

namespace regocal {

struct ThreadSplit {
  std::size_t workers = 1;  // runs at a time
  int threads_each = 1;     // OpenMP threads per run
};

// `items` runs on context.threads threads (0 = all cores): min(items, threads) workers, the
// threads shared out evenly among them.
ThreadSplit split_threads(std::size_t items, const RunContext& context);

// Calls job(i) for every i in [0, count) on `workers` threads. After the first exception no new
// item starts; it is rethrown once every worker has stopped.
void for_each_concurrently(std::size_t count, std::size_t workers, const std::function<void(std::size_t)>& job);

// The context for runs that share `context` from several threads: `threads_each` threads and a
// progress callback serialised by a mutex (callbacks are written for one caller).
RunContext shared_context(const RunContext& context, int threads_each);

// Where the files of run i of a batch go: a batch shares one output directory, so each run gets a
// subdirectory (created here), named by its seed when the seeds are distinct (replicates), else by
// its index; every run gets `dir` itself when it is empty or the batch has one run. Shared by the
// evaluators that run a batch (the embedded engine, the MPI farm).
std::vector<std::string> batch_output_dirs(const std::vector<json>& configs, const std::string& dir);

// The batch step of an evaluator that runs locally: the single-seed configs side by side on the
// context's threads (split_threads, shared_context), each through `run_one` with its own output
// directory (batch_output_dirs). EngineEvaluator and LiggghtsEvaluator both run their batches here.
using SingleRun = std::function<Evaluation(const json& config, const RunContext& context)>;
std::vector<Evaluation> evaluate_side_by_side(const std::vector<json>& singles, const RunContext& context,
                                              const SingleRun& run_one);

// How this process's OpenMP threads wait for each other. libgomp reads OMP_WAIT_POLICY and
// GOMP_SPINCOUNT once, when the library loads (before main), so a program chooses by setting one
// and re-executing itself (same PID, same arguments) first thing in main. Measured
// (docs/benchmarks.md, "Two threads"):
//  - when nothing else is runnable on the machine, threads that spin up to 1e7 times (~0.27 s here)
//    before sleeping run the 5,000-grain cylinder 1.9-2x faster on 2 threads than on 1, against
//    ~1.5x when they sleep at once (PASSIVE): a run does ~5 fork/joins per step, and waking a
//    sleeping thread costs more than the work between them; an idle thread still sleeps 0.27 s
//    after the last run, so an idle server burns nothing;
//  - when anything else is runnable, spinning holds the core the partner thread needs (9-17x the
//    CPU of a 2-thread repose run at load 10, docs/repose.md): PASSIVE.
// "Anything else runnable" is read from /proc/loadavg's count of runnable tasks, sampled 5 times
// over 50 ms at start: busy when another task is runnable in at least 3 samples (a process that
// holds a core is runnable in all; a pipeline's other end starting beside us in one or two). Does nothing when the user set either variable (their choice stands), or
// when re-executing fails (the library's default is kept); otherwise does not return.
void reexec_with_openmp_wait_policy(char** argv);

}  // namespace regocal
