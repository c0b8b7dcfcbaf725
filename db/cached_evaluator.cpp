#include "db/cached_evaluator.hpp"

#include "engine/evaluator/concurrency.hpp"
#include "engine/evaluator/replicates.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "db/owner.hpp"
#include "db/run_store.hpp"

namespace regocal {

namespace {

enum class ClaimOutcome { hit, owned, wait };

struct ClaimResult {
  ClaimOutcome outcome = ClaimOutcome::wait;
  std::optional<StoredRun> run;  // when hit
  bool takeover = false;         // when owned: replaced a stale claim
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

struct CachedEvaluator::Impl {
  Impl(Database& d, Evaluator& e, CachedEvaluatorOptions o)
      : db(d), inner(e), options(std::move(o)), runs(d), me(detail::this_process()) {
    if (!options.canonicalize) options.canonicalize = [](const json& c) { return canonical_form(c); };
    heartbeat = std::thread([this] { heartbeat_loop(); });
  }

  ~Impl() {
    {
      std::lock_guard<std::mutex> g(hb_mutex);
      stopping = true;
    }
    hb_cv.notify_all();
    heartbeat.join();
  }

  // Refreshes the heartbeat of every claim this process holds, so other hosts see it is alive.
  void heartbeat_loop() {
    std::unique_lock<std::mutex> g(hb_mutex);
    const auto interval = std::chrono::duration<double>(std::max(0.01, options.heartbeat_interval_s));
    while (!stopping) {
      hb_cv.wait_for(g, interval, [this] { return stopping; });
      if (stopping || active.load() == 0) continue;
      g.unlock();
      try {
        Statement s(db, "UPDATE run_claims SET heartbeat_at = ? WHERE owner_host = ? AND owner_pid = ? AND owner_start = ?");
        s.bind(1, unix_now_s()).bind(2, me.host).bind(3, static_cast<std::int64_t>(me.pid)).bind(4, me.start);
        s.run();
      } catch (const std::exception&) {
        // A busy database delays this beat; the next one retries. stale_after_s spans many beats.
      }
      g.lock();
    }
  }

  ClaimResult try_claim(const std::string& key) {
    return db.transaction([&] {
      ClaimResult r;
      if ((r.run = runs.lookup(key))) {
        r.outcome = ClaimOutcome::hit;
        return r;
      }
      const double now = unix_now_s();
      std::optional<detail::ProcessIdentity> owner;
      double heartbeat_at = 0.0;
      {
        Statement s(db, "SELECT owner_host, owner_pid, owner_start, heartbeat_at FROM run_claims WHERE key = ?");
        s.bind(1, key);
        if (s.step()) {
          owner = detail::ProcessIdentity{s.text(0), static_cast<long>(s.int64(1)), s.text(2)};
          heartbeat_at = s.real(3);
        }
      }
      if (owner) {
        const bool mine = owner->host == me.host && owner->pid == me.pid && owner->start == me.start;
        const bool stale = !mine && (detail::process_is_gone(*owner) || now - heartbeat_at > options.stale_after_s);
        if (!stale) {
          r.outcome = ClaimOutcome::wait;
          return r;
        }
        Statement s(db,
                    "UPDATE run_claims SET owner_host = ?, owner_pid = ?, owner_start = ?, claimed_at = ?, "
                    "heartbeat_at = ? WHERE key = ?");
        s.bind(1, me.host).bind(2, static_cast<std::int64_t>(me.pid)).bind(3, me.start).bind(4, now).bind(5, now).bind(6, key);
        s.run();
        r.outcome = ClaimOutcome::owned;
        r.takeover = true;
        return r;
      }
      Statement s(db,
                  "INSERT INTO run_claims (key, owner_host, owner_pid, owner_start, claimed_at, heartbeat_at) "
                  "VALUES (?, ?, ?, ?, ?, ?)");
      s.bind(1, key).bind(2, me.host).bind(3, static_cast<std::int64_t>(me.pid)).bind(4, me.start).bind(5, now).bind(6, now);
      s.run();
      r.outcome = ClaimOutcome::owned;
      return r;
    });
  }

  // Deletes our claim on `key` (only ours: a claim someone took over from us stays theirs).
  void release(const std::string& key) {
    Statement s(db, "DELETE FROM run_claims WHERE key = ? AND owner_host = ? AND owner_pid = ? AND owner_start = ?");
    s.bind(1, key).bind(2, me.host).bind(3, static_cast<std::int64_t>(me.pid)).bind(4, me.start);
    s.run();
  }

  void release_quietly(const std::string& key) noexcept {
    try {
      release(key);
    } catch (...) {
      // The claim then goes stale (dead owner or old heartbeat) and is taken over later.
    }
  }

  Evaluation evaluate_keyed(const json& config, const json& canonical, const std::string& key, const RunContext& ctx) {
    if (auto hit = runs.lookup(key)) return served(std::move(*hit), key);
    bool waited = false;
    for (;;) {
      ClaimResult c = try_claim(key);
      if (c.outcome == ClaimOutcome::hit) return served(std::move(*c.run), key);
      if (c.outcome == ClaimOutcome::owned) {
        if (c.takeover) add([](CacheStats& s) { ++s.takeovers; });
        break;
      }
      if (!waited) add([](CacheStats& s) { ++s.waits; });
      waited = true;
      if (ctx.cancel && ctx.cancel->load()) {
        throw SimulationError("cancelled while waiting for run " + key + ", which another evaluator is simulating");
      }
      std::this_thread::sleep_for(std::chrono::duration<double>(options.poll_interval_s));
    }

    ++active;
    struct ActiveGuard {
      std::atomic<int>& n;
      ~ActiveGuard() { --n; }
    } guard{active};
    const auto t0 = std::chrono::steady_clock::now();
    Evaluation ev;
    try {
      ev = inner.evaluate(config, ctx);
    } catch (...) {
      const double wall = seconds_since(t0);
      add([&](CacheStats& s) {
        ++s.failures;
        s.simulated_s += wall;
      });
      release_quietly(key);
      after_store(key, false);
      throw;
    }
    const double wall = seconds_since(t0);
    try {
      // Row and claim release commit together: a crash between them cannot leave a claim on a
      // stored run or a run without its full row.
      db.transaction([&] {
        runs.insert(canonical, ev.result, wall);
        release(key);
      });
    } catch (...) {
      release_quietly(key);
      after_store(key, false);
      throw;
    }
    after_store(key, true);
    add([&](CacheStats& s) {
      ++s.misses;
      s.simulated_s += wall;
    });
    Evaluation out;
    out.result = std::move(ev.result);
    out.cached = false;
    out.key = key;
    return out;
  }

  void after_store(const std::string& key, bool stored) {
    if (options.after_store) options.after_store(key, stored);
  }

  Evaluation served(StoredRun run, const std::string& key) {
    add([](CacheStats& s) { ++s.hits; });
    Evaluation e;
    e.result = std::move(run.results);
    e.cached = true;
    e.key = key;
    return e;
  }

  template <class F>
  void add(F&& f) {
    std::lock_guard<std::mutex> g(stats_mutex);
    f(counters);
  }

  Database& db;
  Evaluator& inner;
  CachedEvaluatorOptions options;
  RunStore runs;
  const detail::ProcessIdentity me;

  mutable std::mutex stats_mutex;
  CacheStats counters;

  std::atomic<int> active{0};
  std::mutex hb_mutex;
  std::condition_variable hb_cv;
  bool stopping = false;
  std::thread heartbeat;
};

CachedEvaluator::CachedEvaluator(Database& db, Evaluator& inner, CachedEvaluatorOptions options)
    : impl_(std::make_unique<Impl>(db, inner, std::move(options))) {}

CachedEvaluator::~CachedEvaluator() = default;

Evaluation CachedEvaluator::evaluate(const json& config, const RunContext& context) {
  if (has_replicates(config)) return evaluate_batch({config}, context).front();
  json canonical = impl_->options.canonicalize(config);
  std::string key = run_key(canonical);
  return impl_->evaluate_keyed(config, canonical, key, context);
}

std::vector<Evaluation> CachedEvaluator::evaluate_batch(const std::vector<json>& configs, const RunContext& context) {
  // Replicates: every single-seed run is cached on its own; the aggregate is recomputed from them
  // and reported under the key of the replicate config (which covers the seed set).
  if (std::any_of(configs.begin(), configs.end(), [](const json& c) { return has_replicates(c); })) {
    std::vector<Evaluation> out = evaluate_with_replicates(
        configs, context, [this](const std::vector<json>& singles, const RunContext& c) { return evaluate_batch(singles, c); });
    for (size_t i = 0; i < configs.size(); ++i)
      if (has_replicates(configs[i])) out[i].key = run_key(canonical_replicate_form(configs[i], impl_->options.canonicalize));
    return out;
  }
  const size_t n = configs.size();
  std::vector<json> canon(n);
  std::vector<std::string> keys(n);
  for (size_t i = 0; i < n; ++i) {
    canon[i] = impl_->options.canonicalize(configs[i]);
    keys[i] = run_key(canon[i]);
  }
  // The first occurrence of each key is evaluated; later ones copy its result as cached.
  std::map<std::string, size_t> first;
  std::vector<size_t> todo;
  for (size_t i = 0; i < n; ++i) {
    if (first.emplace(keys[i], i).second) todo.push_back(i);
  }
  std::vector<std::optional<Evaluation>> out(n);
  std::vector<size_t> misses;
  for (size_t i : todo) {
    if (auto hit = impl_->runs.lookup(keys[i])) {
      out[i] = impl_->served(std::move(*hit), keys[i]);
    } else {
      misses.push_back(i);
    }
  }

  const ThreadSplit split = split_threads(misses.size(), context);
  const size_t slots = impl_->options.inner_slots;
  const size_t workers = !impl_->options.parallel_batch ? 1 : slots > 0 ? std::min(misses.size(), slots) : split.workers;
  if (workers <= 1) {
    for (size_t i : misses) out[i] = impl_->evaluate_keyed(configs[i], canon[i], keys[i], context);
  } else {
    const RunContext sub = shared_context(context, slots > 0 ? context.threads : split.threads_each);
    for_each_concurrently(misses.size(), workers, [&](size_t m) {
      const size_t i = misses[m];
      out[i] = impl_->evaluate_keyed(configs[i], canon[i], keys[i], sub);
    });
  }

  std::vector<Evaluation> result;
  result.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    if (out[i]) {
      result.push_back(*out[i]);  // copied: a later repeat may still read it
    } else {
      // A repeat of an earlier key in this batch: the same result, not simulated again.
      Evaluation e = *out[first.at(keys[i])];
      e.cached = true;
      impl_->add([](CacheStats& s) { ++s.hits; });
      result.push_back(std::move(e));
    }
  }
  return result;
}

CacheStats CachedEvaluator::stats() const {
  std::lock_guard<std::mutex> g(impl_->stats_mutex);
  return impl_->counters;
}

}  // namespace regocal
