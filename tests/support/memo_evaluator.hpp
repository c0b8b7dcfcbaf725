#pragma once
// The embedded engine behind an in-memory run cache, for tests that revisit configs (a calibration's
// box centre, a diagnosis's runs at the incumbent, an engine twin's null data) without a database.
// A hit comes back with `cached` set, as from the run cache (db/cached_evaluator.hpp). Sums the
// CPU seconds of the runs it simulates (process CPU time: the runs side by side in a batch are all
// counted, and nothing else runs meanwhile).
#include <ctime>
#include <map>
#include <string>
#include <vector>

#include "engine/evaluator/evaluator.hpp"

namespace regocal::test {

class MemoEvaluator final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext& context) override { return evaluate_batch({config}, context).front(); }
  // A batch's new configs run side by side (replicate seeds included), as the engine's own batch.
  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override {
    requests += static_cast<int>(configs.size());
    std::vector<json> fresh;
    std::map<std::string, bool> new_in_batch;
    for (const json& c : configs) {
      const std::string key = c.dump();
      if (!memo_.count(key) && !new_in_batch.count(key)) fresh.push_back(c), new_in_batch[key] = true;
    }
    if (!fresh.empty()) {
      const std::clock_t start = std::clock();
      const std::vector<Evaluation> done = engine_.evaluate_batch(fresh, context);
      cpu_s += static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
      for (size_t i = 0; i < fresh.size(); ++i) {
        if (memo_.emplace(fresh[i].dump(), done[i]).second) ++simulated;
      }
    }
    std::vector<Evaluation> out;
    for (const json& c : configs) {
      const std::string key = c.dump();
      out.push_back(memo_.at(key));
      // The first request of a config simulated in this batch is the simulation; the rest are hits.
      auto it = new_in_batch.find(key);
      if (it != new_in_batch.end() && it->second) it->second = false;
      else out.back().cached = true;
    }
    return out;
  }
  int simulated = 0;
  int requests = 0;  // configs asked for, hits included
  double cpu_s = 0.0;

 private:
  EngineEvaluator engine_;
  std::map<std::string, Evaluation> memo_;
};

}  // namespace regocal::test
