#pragma once
// The run cache in front of any Evaluator. Every evaluation is keyed by run_key(canonical form):
//  - hit: the stored result is returned (Evaluation.cached = true), the inner evaluator is not called;
//  - miss: the key is first CLAIMED in the database (table run_claims), then the inner evaluator
//    runs, then result and claim release are committed in one transaction.
// A key is never simulated twice, across threads, processes and restarts: whoever finds a live claim
// by someone else waits (polling) until the run row appears. A claim is stale, and is taken over, when
// its owner is on this host and its process is gone (pid absent, zombie, or reused with another start
// time), or when its heartbeat (refreshed by a background thread while the owner works) is older than
// `stale_after_s`. If the inner evaluation throws, the claim is released, nothing is stored, and the
// exception propagates; a waiter then claims the key itself.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "db/database.hpp"
#include "engine/evaluator/evaluator.hpp"

namespace regocal {

struct CacheStats {
  std::uint64_t hits = 0;      // served from the store (including after waiting for another owner)
  std::uint64_t misses = 0;    // inner evaluations that succeeded and were stored
  std::uint64_t failures = 0;  // inner evaluations that threw
  std::uint64_t waits = 0;     // evaluations that found a live claim and waited for it
  std::uint64_t takeovers = 0; // stale claims taken over
  double simulated_s = 0.0;    // wall seconds spent in inner evaluations (successful or not)
};

struct CachedEvaluatorOptions {
  // Config -> canonical form; the key hashes its dump. Must include "experiment" and
  // "engine_version". Empty = regocal::canonical_form.
  std::function<json(const json&)> canonicalize;
  double poll_interval_s = 0.05;       // how often a waiter looks for the run row
  double heartbeat_interval_s = 5.0;   // how often an owner refreshes its claims
  double stale_after_s = 60.0;         // a claim without heartbeat for this long is abandoned
  bool parallel_batch = true;          // evaluate_batch runs misses concurrently
  // How many misses of a batch the inner evaluator takes at once. 0 (the default): one per thread
  // of the context, which the inner runs then share (the embedded engine runs on these cores). An
  // inner evaluator with runs elsewhere (the MPI farm: one per worker rank) gives its own number;
  // each of its runs then gets the context's threads unchanged.
  std::size_t inner_slots = 0;
  // Called once for every inner evaluation this evaluator ran (a miss it owned): stored = true
  // after the run's row committed, false when the evaluation threw or its row could not be
  // stored. Lets whatever the inner evaluator wrote beside the result (regocal serve keeps a run's
  // engine files, service/http/run_files.hpp) be kept only for stored runs. Must not throw. May
  // be empty.
  std::function<void(const std::string& key, bool stored)> after_store;
};

class CachedEvaluator final : public Evaluator {
 public:
  // `db` and `inner` must outlive this object. When batches run in parallel, `inner` is called
  // from several threads at once (EngineEvaluator allows that).
  CachedEvaluator(Database& db, Evaluator& inner, CachedEvaluatorOptions options = {});
  ~CachedEvaluator() override;

  // Waiting for another owner honours context.cancel (throws SimulationError when set).
  Evaluation evaluate(const json& config, const RunContext& context) override;
  // Results in the order of `configs`. Hits are served at once; distinct missing keys are evaluated
  // by min(misses, threads) workers, each given threads / workers threads (context.threads 0 = all
  // cores), or by min(misses, inner_slots) workers when that is set; a key repeated within the
  // batch is evaluated once and served cached to the others.
  // The first exception thrown by any evaluation is rethrown after all workers stopped.
  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override;

  CacheStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace regocal
