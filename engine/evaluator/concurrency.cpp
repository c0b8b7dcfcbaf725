#include "engine/evaluator/concurrency.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <exception>
#include <filesystem>
#include <memory>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

namespace regocal {

ThreadSplit split_threads(std::size_t items, const RunContext& context) {
  const int total = context.threads > 0 ? context.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  ThreadSplit s;
  s.workers = std::max<std::size_t>(1, std::min(items, static_cast<std::size_t>(total)));
  s.threads_each = std::max(1, total / static_cast<int>(s.workers));
  return s;
}

void for_each_concurrently(std::size_t count, std::size_t workers, const std::function<void(std::size_t)>& job) {
  if (workers <= 1 || count <= 1) {
    for (std::size_t i = 0; i < count; ++i) job(i);
    return;
  }
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr first_error;
  std::mutex error_mutex;
  std::vector<std::thread> pool;
  for (std::size_t w = 0; w < std::min(workers, count); ++w) {
    pool.emplace_back([&] {
      for (;;) {
        const std::size_t i = next.fetch_add(1);
        if (i >= count || failed.load()) return;
        try {
          job(i);
        } catch (...) {
          std::lock_guard<std::mutex> g(error_mutex);
          if (!first_error) first_error = std::current_exception();
          failed = true;
        }
      }
    });
  }
  for (auto& t : pool) t.join();
  if (first_error) std::rethrow_exception(first_error);
}

RunContext shared_context(const RunContext& context, int threads_each) {
  RunContext sub = context;
  sub.threads = threads_each;
  if (context.progress) {
    auto progress_mutex = std::make_shared<std::mutex>();
    sub.progress = [progress_mutex, cb = context.progress](const Progress& p) {
      std::lock_guard<std::mutex> g(*progress_mutex);
      cb(p);
    };
  }
  return sub;
}

std::vector<std::string> batch_output_dirs(const std::vector<json>& configs, const std::string& dir) {
  std::vector<std::string> out(configs.size(), dir);
  if (dir.empty() || configs.size() <= 1) return out;
  std::set<std::string> seeds;
  for (const auto& c : configs) seeds.insert(c.contains("seed") ? c["seed"].dump() : "1");
  for (std::size_t i = 0; i < configs.size(); ++i) {
    out[i] = dir + "/" + (seeds.size() == configs.size() ? "seed" + (configs[i].contains("seed") ? configs[i]["seed"].dump() : std::string("1"))
                                                         : "run" + std::to_string(i));
    std::filesystem::create_directories(out[i]);
  }
  return out;
}

std::vector<Evaluation> evaluate_side_by_side(const std::vector<json>& singles, const RunContext& context,
                                              const SingleRun& run_one) {
  const ThreadSplit split = split_threads(singles.size(), context);
  const RunContext sub = shared_context(context, split.threads_each);
  const std::vector<std::string> dirs = batch_output_dirs(singles, context.output_dir);
  std::vector<Evaluation> out(singles.size());
  for_each_concurrently(singles.size(), split.workers, [&](std::size_t i) {
    RunContext mine = sub;
    mine.output_dir = dirs[i];
    out[i] = run_one(singles[i], mine);
  });
  return out;
}

namespace {

// Runnable tasks on the machine besides the reader, from /proc/loadavg ("0.52 0.58 0.59 2/345
// 12345": 2 runnable now, the reader one of them); -1 when it cannot be read.
int other_runnable_tasks() {
  std::ifstream in("/proc/loadavg");
  double l1, l5, l15;
  char slash;
  int running = 0, total = 0;
  if (!(in >> l1 >> l5 >> l15 >> running >> slash >> total)) return -1;
  return running - 1;
}

}  // namespace

void reexec_with_openmp_wait_policy(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") != nullptr || std::getenv("GOMP_SPINCOUNT") != nullptr) return;
  // A task that keeps a core busy is runnable at every sample; the other end of a shell pipeline
  // starting beside us (| awk) or a parent shell is runnable at one or two. Unreadable counts as busy.
  int busy_samples = 0;
  for (int i = 0; i < 5; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    busy_samples += other_runnable_tasks() != 0;
  }
  const bool busy = busy_samples >= 3;
  const int set = busy ? setenv("OMP_WAIT_POLICY", "PASSIVE", 1) : setenv("GOMP_SPINCOUNT", "10000000", 1);
  if (set == 0) execv("/proc/self/exe", argv);
}

}  // namespace regocal
