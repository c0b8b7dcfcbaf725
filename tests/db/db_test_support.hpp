#pragma once
// Shared by the db tests: a scratch directory (tests/support/scratch_dir.hpp), a toy canonical
// form and an Evaluator that computes its result from the config (no engine), counting every call.
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "engine/evaluator/evaluator.hpp"
#include "tests/support/scratch_dir.hpp"

namespace regocal::test {

// Toy canonical form: defaults filled in (y_m = 0, seed = 1) and an engine version stamped unless
// the config names one, like regocal::canonical_form does for real experiments.
inline json toy_canonical(const json& config) {
  json c = config;
  if (!c.contains("experiment")) c["experiment"] = "toy";
  if (!c.contains("y_m")) c["y_m"] = 0.0;
  if (!c.contains("seed")) c["seed"] = 1;
  if (!c.contains("engine_version")) c["engine_version"] = "toy-engine-1";
  return c;
}

inline json toy_config(double x_m, double y_m = 0.0) { return json{{"x_m", x_m}, {"y_m", y_m}}; }

// The result every toy evaluation must produce: distance from the origin.
inline double toy_distance_m(const json& config) {
  return std::hypot(config.at("x_m").get<double>(), config.value("y_m", 0.0));
}

class CountingEvaluator final : public Evaluator {
 public:
  explicit CountingEvaluator(double work_s = 0.0) : work_s_(work_s) {}

  Evaluation evaluate(const json& config, const RunContext& context) override {
    calls_.fetch_add(1);
    {
      std::lock_guard<std::mutex> g(mutex_);
      xs_.push_back(config.at("x_m").get<double>());
      threads_seen_.insert(context.threads);
    }
    if (work_s_ > 0) std::this_thread::sleep_for(std::chrono::duration<double>(work_s_));
    if (during) during();
    if (config.value("fail", false)) throw SimulationError("toy run failed at step 7 (requested by the test)");
    Evaluation e;
    e.result = {{"distance_m", toy_distance_m(config)}, {"label", "a \"quoted\", comma"}};
    return e;
  }

  int calls() const { return calls_.load(); }
  std::vector<double> xs() const {
    std::lock_guard<std::mutex> g(mutex_);
    return xs_;
  }
  std::set<int> threads_seen() const {
    std::lock_guard<std::mutex> g(mutex_);
    return threads_seen_;
  }
  std::function<void()> during;  // runs inside every evaluation, before it returns

 private:
  double work_s_;
  std::atomic<int> calls_{0};
  mutable std::mutex mutex_;
  std::vector<double> xs_;
  std::set<int> threads_seen_;
};

}  // namespace regocal::test
