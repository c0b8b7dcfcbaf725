#include <catch2/catch.hpp>

#include <condition_variable>
#include <fstream>
#include <mutex>
#include <map>
#include <sys/wait.h>
#include <unistd.h>

#include "db/cached_evaluator.hpp"
#include "db/owner.hpp"
#include "db/run_store.hpp"
#include "db_test_support.hpp"

using namespace regocal;

namespace {

CachedEvaluatorOptions toy_options() {
  CachedEvaluatorOptions o;
  o.canonicalize = test::toy_canonical;
  o.poll_interval_s = 0.005;
  return o;
}

std::int64_t scalar(Database& db, const std::string& sql) {
  Statement s(db, sql);
  s.step();
  return s.int64(0);
}

std::string integrity(Database& db) {
  Statement s(db, "PRAGMA integrity_check");
  s.step();
  return s.text(0);
}

void insert_claim(Database& db, const std::string& key, const std::string& host, long pid, const std::string& start,
                  double heartbeat_at) {
  Statement s(db,
              "INSERT INTO run_claims (key, owner_host, owner_pid, owner_start, claimed_at, heartbeat_at) "
              "VALUES (?, ?, ?, ?, ?, ?)");
  s.bind(1, key).bind(2, host).bind(3, static_cast<std::int64_t>(pid)).bind(4, start).bind(5, heartbeat_at);
  s.bind(6, heartbeat_at).run();
}

}  // namespace

TEST_CASE("a miss runs the inner evaluator once and stores, a hit runs it zero times") {
  Database db(":memory:");
  test::CountingEvaluator inner;
  CachedEvaluator cache(db, inner, toy_options());
  RunContext ctx;
  ctx.threads = 1;

  Evaluation first = cache.evaluate(test::toy_config(3.0, 4.0), ctx);
  CHECK_FALSE(first.cached);
  CHECK(first.result["distance_m"].get<double>() == Approx(5.0).epsilon(1e-12));
  CHECK(first.key == run_key(test::toy_canonical(test::toy_config(3.0, 4.0))));
  CHECK(inner.calls() == 1);

  // The same run written differently (default y_m left out vs. given) is the same key.
  Evaluation again = cache.evaluate(json{{"x_m", 3.0}, {"y_m", 4.0}, {"seed", 1}}, ctx);
  CHECK(again.cached);
  CHECK(again.key == first.key);
  CHECK(again.result["distance_m"].get<double>() == Approx(5.0).epsilon(1e-12));
  Evaluation defaulted = cache.evaluate(json{{"x_m", 2.0}}, ctx);
  Evaluation explicit_y = cache.evaluate(json{{"x_m", 2.0}, {"y_m", 0.0}}, ctx);
  CHECK(explicit_y.cached);
  CHECK(explicit_y.key == defaulted.key);
  CHECK(inner.calls() == 2);

  // A new engine version is a different key: the old entry is not served.
  json newer = test::toy_config(3.0, 4.0);
  newer["engine_version"] = "toy-engine-2";
  Evaluation fresh = cache.evaluate(newer, ctx);
  CHECK_FALSE(fresh.cached);
  CHECK(fresh.key != first.key);
  CHECK(inner.calls() == 3);

  CacheStats s = cache.stats();
  CHECK(s.hits == 2);
  CHECK(s.misses == 3);
  CHECK(s.failures == 0);
  CHECK(s.simulated_s >= 0.0);
  CHECK(scalar(db, "SELECT count(*) FROM runs") == 3);
  CHECK(scalar(db, "SELECT count(*) FROM run_claims") == 0);

  // A second cache object on the same store (think: after a restart) serves it too.
  test::CountingEvaluator other_inner;
  CachedEvaluator restarted(db, other_inner, toy_options());
  CHECK(restarted.evaluate(test::toy_config(3.0, 4.0), ctx).cached);
  CHECK(other_inner.calls() == 0);
}

TEST_CASE("an inner failure stores nothing, releases the claim and is retried next time") {
  Database db(":memory:");
  test::CountingEvaluator inner;
  CachedEvaluator cache(db, inner, toy_options());
  json bad = test::toy_config(1.0);
  bad["fail"] = true;
  CHECK_THROWS_AS(cache.evaluate(bad, RunContext{}), SimulationError);
  CHECK(scalar(db, "SELECT count(*) FROM runs") == 0);
  CHECK(scalar(db, "SELECT count(*) FROM run_claims") == 0);
  CHECK_THROWS_WITH(cache.evaluate(bad, RunContext{}), Catch::Contains("step 7"));
  CHECK(inner.calls() == 2);
  CHECK(cache.stats().failures == 2);
  CHECK(cache.stats().misses == 0);
}

TEST_CASE("after_store hears of every inner evaluation: stored after its row committed, or not stored") {
  Database db(":memory:");
  test::CountingEvaluator inner;
  std::vector<std::pair<std::string, bool>> heard;
  CachedEvaluatorOptions o = toy_options();
  o.after_store = [&](const std::string& key, bool stored) {
    // The row is there when the hook hears "stored", and absent otherwise.
    CHECK(RunStore(db).lookup(key).has_value() == stored);
    heard.emplace_back(key, stored);
  };
  CachedEvaluator cache(db, inner, o);
  const Evaluation miss = cache.evaluate(test::toy_config(3.0, 4.0), RunContext{});
  REQUIRE(heard.size() == 1);
  CHECK(heard[0] == std::make_pair(miss.key, true));
  cache.evaluate(test::toy_config(3.0, 4.0), RunContext{});  // a hit: nothing ran, nothing heard
  CHECK(heard.size() == 1);
  json bad = test::toy_config(1.0);
  bad["fail"] = true;
  CHECK_THROWS_AS(cache.evaluate(bad, RunContext{}), SimulationError);
  REQUIRE(heard.size() == 2);
  CHECK(heard[1] == std::make_pair(run_key(test::toy_canonical(bad)), false));
  // Batches: every miss is heard once, repeats and hits not at all (one thread: the hook and its
  // CHECK run on this one).
  RunContext one;
  one.threads = 1;
  cache.evaluate_batch({test::toy_config(5.0), test::toy_config(6.0), test::toy_config(5.0), test::toy_config(3.0, 4.0)}, one);
  CHECK(heard.size() == 4);
}

TEST_CASE("several processes evaluating overlapping keys simulate each key exactly once") {
  test::ScratchDir dir;
  const std::string path = dir.file("shared.db");  // not created yet: the children race to create it
  const int keys = 24;
  const int procs = 3;
  std::vector<pid_t> children;
  for (int p = 0; p < procs; ++p) {
    pid_t pid = fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      int code = 0;
      try {
        Database db(path);
        test::CountingEvaluator inner(0.01);  // some work, so the processes overlap
        CachedEvaluator cache(db, inner, toy_options());
        for (int k = 0; k < keys; ++k) {
          // Each process walks the keys in its own order: forward, backward, odd-first.
          int i = p == 0 ? k : p == 1 ? keys - 1 - k : k < keys / 2 ? 2 * k + 1 : 2 * (k - keys / 2);
          Evaluation e = cache.evaluate(test::toy_config(i, 1.0), RunContext{});
          if (std::abs(e.result["distance_m"].get<double>() - std::hypot(i, 1.0)) > 1e-12) code = 3;
        }
        std::ofstream f(dir.file("evaluated-" + std::to_string(p) + ".txt"));
        for (double x : inner.xs()) f << x << "\n";
      } catch (const std::exception& e) {
        std::ofstream f(dir.file("error-" + std::to_string(p) + ".txt"));
        f << e.what();
        code = 2;
      }
      _exit(code);
    }
    children.push_back(pid);
  }
  for (pid_t c : children) {
    int status = 0;
    REQUIRE(waitpid(c, &status, 0) == c);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 0);
  }
  std::multiset<double> evaluated;
  for (int p = 0; p < procs; ++p) {
    std::ifstream err(dir.file("error-" + std::to_string(p) + ".txt"));
    std::string msg((std::istreambuf_iterator<char>(err)), std::istreambuf_iterator<char>());
    INFO("child " << p << " error: " << msg);
    CHECK(msg.empty());
    std::ifstream f(dir.file("evaluated-" + std::to_string(p) + ".txt"));
    double x;
    while (f >> x) evaluated.insert(x);
  }
  CHECK(evaluated.size() == static_cast<size_t>(keys));  // the sum of inner counts: no duplicates
  CHECK(std::set<double>(evaluated.begin(), evaluated.end()).size() == static_cast<size_t>(keys));
  Database db(path);
  CHECK(scalar(db, "SELECT count(*) FROM runs") == keys);
  CHECK(scalar(db, "SELECT count(*) FROM run_claims") == 0);
  CHECK(integrity(db) == "ok");
}

TEST_CASE("several threads, sharing one connection or each with its own, simulate each key once") {
  test::ScratchDir dir;
  const std::string path = dir.file("threads.db");
  const int keys = 16;
  test::CountingEvaluator inner(0.005);
  {
    Database shared(path);
    CachedEvaluator cache(shared, inner, toy_options());
    std::vector<std::thread> pool;
    for (int t = 0; t < 4; ++t) {
      pool.emplace_back([&, t] {
        for (int k = 0; k < keys; ++k) cache.evaluate(test::toy_config((k + 5 * t) % keys), RunContext{});
      });
    }
    for (auto& th : pool) th.join();
    CHECK(cache.stats().misses == static_cast<std::uint64_t>(keys));
    CHECK(cache.stats().hits == static_cast<std::uint64_t>(3 * keys));
  }
  CHECK(inner.calls() == keys);
  // Own connection per thread, keys 8..23: only the 8 new ones are simulated.
  std::vector<std::thread> pool;
  for (int t = 0; t < 4; ++t) {
    pool.emplace_back([&, t] {
      Database db(path);
      CachedEvaluator cache(db, inner, toy_options());
      for (int k = 0; k < keys; ++k) cache.evaluate(test::toy_config(8 + (k + 3 * t) % keys), RunContext{});
    });
  }
  for (auto& th : pool) th.join();
  CHECK(inner.calls() == keys + 8);
  auto xs = inner.xs();
  CHECK(std::set<double>(xs.begin(), xs.end()).size() == xs.size());
  Database db(path);
  CHECK(scalar(db, "SELECT count(*) FROM runs") == keys + 8);
  CHECK(integrity(db) == "ok");
}

TEST_CASE("a stale claim is taken over, a live one is waited for and its result served") {
  Database db(":memory:");
  test::CountingEvaluator inner;
  CachedEvaluator cache(db, inner, toy_options());
  const auto me = detail::this_process();

  // Owner on this host whose process has exited.
  pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) _exit(0);
  waitpid(child, nullptr, 0);
  json dead_cfg = test::toy_config(7.0);
  insert_claim(db, run_key(test::toy_canonical(dead_cfg)), me.host, child, "1", unix_now_s());
  Evaluation e = cache.evaluate(dead_cfg, RunContext{});
  CHECK_FALSE(e.cached);
  CHECK(inner.calls() == 1);

  // Owner on another host that stopped sending heartbeats an hour ago.
  json silent_cfg = test::toy_config(8.0);
  insert_claim(db, run_key(test::toy_canonical(silent_cfg)), "elsewhere", 1, "1", unix_now_s() - 3600.0);
  CHECK_FALSE(cache.evaluate(silent_cfg, RunContext{}).cached);
  CHECK(inner.calls() == 2);
  CHECK(cache.stats().takeovers == 2);

  // A live owner on another host: we wait, it finishes, we are served its result.
  json live_cfg = test::toy_config(9.0);
  json live_canon = test::toy_canonical(live_cfg);
  insert_claim(db, run_key(live_canon), "elsewhere", 1, "1", unix_now_s());
  std::thread other([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    RunStore runs(db);
    db.transaction([&] {
      runs.insert(live_canon, json{{"distance_m", 9.0}, {"by", "elsewhere"}}, 3.0);
      db.exec("DELETE FROM run_claims WHERE owner_host = 'elsewhere'");
    });
  });
  Evaluation served = cache.evaluate(live_cfg, RunContext{});
  other.join();
  CHECK(served.cached);
  CHECK(served.result["by"] == "elsewhere");
  CHECK(inner.calls() == 2);
  CHECK(cache.stats().waits == 1);

  // Waiting honours cancellation.
  json blocked = test::toy_config(10.0);
  insert_claim(db, run_key(test::toy_canonical(blocked)), "elsewhere", 1, "1", unix_now_s());
  std::atomic<bool> cancel{true};
  RunContext ctx;
  ctx.cancel = &cancel;
  CHECK_THROWS_WITH(cache.evaluate(blocked, ctx), Catch::Contains("cancelled while waiting"));
  CHECK(inner.calls() == 2);
}

TEST_CASE("the owner refreshes its claim's heartbeat while the inner evaluation runs") {
  Database db(":memory:");
  test::CountingEvaluator inner(0.5);
  CachedEvaluatorOptions o = toy_options();
  o.heartbeat_interval_s = 0.02;
  CachedEvaluator cache(db, inner, o);
  double beat_age_s = -1.0, claim_age_s = -1.0;
  inner.during = [&] {
    Statement s(db, "SELECT heartbeat_at - claimed_at, ? - claimed_at FROM run_claims");
    s.bind(1, unix_now_s());
    if (s.step()) {
      beat_age_s = s.real(0);
      claim_age_s = s.real(1);
    }
  };
  cache.evaluate(test::toy_config(1.5), RunContext{});
  // 0.5 s of work at a 0.02 s interval: the heartbeat moved well past the claim time, and never
  // beyond the present.
  CHECK(claim_age_s >= 0.5);
  CHECK(beat_age_s > 0.1);
  CHECK(beat_age_s <= claim_age_s);
}

TEST_CASE("evaluate_batch keeps order, serves hits and repeats, and splits threads over misses") {
  Database db(":memory:");
  test::CountingEvaluator inner(0.01);
  CachedEvaluator cache(db, inner, toy_options());
  cache.evaluate(test::toy_config(1.0), RunContext{});  // pre-stored
  REQUIRE(inner.calls() == 1);
  std::vector<json> batch = {test::toy_config(1.0), test::toy_config(2.0), test::toy_config(3.0),
                             test::toy_config(2.0), test::toy_config(4.0)};
  RunContext ctx;
  ctx.threads = 6;
  int progress_calls = 0;
  ctx.progress = [&](const Progress&) { ++progress_calls; };
  auto out = cache.evaluate_batch(batch, ctx);
  REQUIRE(out.size() == batch.size());
  for (size_t i = 0; i < batch.size(); ++i) {
    CHECK(out[i].result["distance_m"].get<double>() == Approx(test::toy_distance_m(batch[i])).epsilon(1e-12));
    CHECK(out[i].key == run_key(test::toy_canonical(batch[i])));
  }
  CHECK(out[0].cached);
  CHECK_FALSE(out[1].cached);
  CHECK_FALSE(out[2].cached);
  CHECK(out[3].cached);  // repeat of [1] within the batch
  CHECK_FALSE(out[4].cached);
  CHECK(inner.calls() == 1 + 3);
  // Three misses on six threads: three workers of two threads each.
  CHECK(inner.threads_seen() == std::set<int>{0, 2});  // 0 from the single evaluate above

  // A failing member propagates after the others finished; what succeeded stays stored.
  json bad = test::toy_config(5.0);
  bad["fail"] = true;
  CHECK_THROWS_AS(cache.evaluate_batch({test::toy_config(6.0), bad, test::toy_config(7.0)}, ctx), SimulationError);
  CHECK(scalar(db, "SELECT count(*) FROM runs WHERE json_extract(inputs, '$.x_m') = 5.0") == 0);
  CHECK(scalar(db, "SELECT count(*) FROM run_claims") == 0);
}

TEST_CASE("inner_slots: a batch's misses run that many at once, each with the context's threads (the MPI farm's ranks)") {
  Database db(":memory:");
  test::CountingEvaluator inner;
  CachedEvaluatorOptions o = toy_options();
  o.inner_slots = 3;
  CachedEvaluator cache(db, inner, o);
  // Every evaluation waits until all three have started: they can only finish if the cache runs
  // them at once, which one thread (ctx.threads = 1) would not without inner_slots.
  std::mutex m;
  std::condition_variable cv;
  int started = 0;
  bool all_at_once = true;
  inner.during = [&] {
    std::unique_lock<std::mutex> g(m);
    ++started;
    cv.notify_all();
    if (!cv.wait_for(g, std::chrono::seconds(30), [&] { return started >= 3; })) all_at_once = false;
  };
  RunContext ctx;
  ctx.threads = 1;
  auto out = cache.evaluate_batch({test::toy_config(1.0), test::toy_config(2.0), test::toy_config(3.0)}, ctx);
  REQUIRE(out.size() == 3);
  CHECK(all_at_once);
  CHECK(inner.calls() == 3);
  CHECK(inner.threads_seen() == std::set<int>{1});  // not split: the runs' threads are the inner's business
}

TEST_CASE("replicates: each single-seed run is cached on its own; the replicate key covers the seed set") {
  Database db(":memory:");
  test::CountingEvaluator inner;
  CachedEvaluator cache(db, inner, toy_options());
  RunContext ctx;
  ctx.threads = 2;
  json rep = test::toy_config(3.0, 4.0);
  rep["replicates"] = {{"count", 3}};
  Evaluation first = cache.evaluate(rep, ctx);
  CHECK(inner.calls() == 3);
  CHECK_FALSE(first.cached);
  CHECK(first.result["distance_m"].get<double>() == Approx(5.0).epsilon(1e-12));
  CHECK(first.result["replicates"]["keys"].size() == 3);
  // Again: nothing simulated, and every single seed is a stored run of its own.
  Evaluation again = cache.evaluate(rep, ctx);
  CHECK(inner.calls() == 3);
  CHECK(again.cached);
  CHECK(again.key == first.key);
  json single = test::toy_config(3.0, 4.0);
  single["seed"] = 2;
  CHECK(cache.evaluate(single, ctx).cached);
  CHECK(inner.calls() == 3);
  // A larger seed set reuses the three stored seeds and runs only the new one; its key differs.
  json four = rep;
  four["replicates"] = {{"seeds", {1, 2, 3, 4}}};
  Evaluation more = cache.evaluate(four, ctx);
  CHECK(inner.calls() == 4);
  CHECK(more.key != first.key);
  CHECK(scalar(db, "SELECT COUNT(*) FROM runs") == 4);
}
