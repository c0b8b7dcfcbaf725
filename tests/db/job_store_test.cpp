#include <catch2/catch.hpp>

#include <csignal>
#include <mutex>
#include <set>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include "db/job_store.hpp"
#include "db_test_support.hpp"

using namespace regocal;

TEST_CASE("a job goes queued -> running -> succeeded and refuses moves out of a finished state") {
  Database db(":memory:");
  JobStore jobs(db);
  json spec = {{"kind", "calibrate"}, {"simulant", "LHS-1"}, {"budget", 40}};
  const double t0 = unix_now_s();
  std::int64_t id = jobs.create(spec);
  auto j = jobs.get(id);
  REQUIRE(j);
  CHECK(j->state == JobState::queued);
  CHECK(j->spec == spec);
  CHECK(j->simulant == std::optional<std::string>("LHS-1"));
  CHECK(j->created_at_s >= t0 - 1e-3);
  CHECK_FALSE(j->started_at_s);

  auto claimed = jobs.claim_next_queued("worker-a");
  REQUIRE(claimed);
  CHECK(claimed->id == id);
  CHECK(claimed->state == JobState::running);
  CHECK(claimed->worker == std::optional<std::string>("worker-a"));
  CHECK(claimed->attempts == 1);
  CHECK_FALSE(jobs.claim_next_queued("worker-b"));  // nothing else queued

  CHECK(jobs.update_progress(id, json{{"stage", "settle"}, {"fraction", 0.25}}));
  CHECK(jobs.get(id)->progress["fraction"].get<double>() == Approx(0.25));
  CHECK(jobs.mark_succeeded(id, json{{"best_loss", 0.0123}}));
  j = jobs.get(id);
  CHECK(j->state == JobState::succeeded);
  CHECK(j->result["best_loss"].get<double>() == Approx(0.0123).epsilon(1e-15));
  REQUIRE(j->finished_at_s);
  CHECK(*j->finished_at_s >= *j->started_at_s);
  CHECK_FALSE(j->worker);
  CHECK_FALSE(jobs.mark_failed(id, "late failure"));
  CHECK_FALSE(jobs.mark_cancelled(id));
  CHECK_FALSE(jobs.update_progress(id, json{{"fraction", 0.5}}));
  CHECK(jobs.get(id)->state == JobState::succeeded);

  std::int64_t bad = jobs.create(json{{"kind", "calibrate"}});
  CHECK_FALSE(jobs.mark_succeeded(bad, json::object()));  // not running yet
  REQUIRE(jobs.mark_running(bad, "worker-c"));
  CHECK(jobs.mark_failed(bad, "field 'budget': must be in [1, 10000]"));
  CHECK(jobs.get(bad)->error == "field 'budget': must be in [1, 10000]");
  CHECK(jobs.get(bad)->to_json()["state"] == "failed");

  CHECK_THROWS_WITH(jobs.create(json::array()), Catch::Contains("spec"));
  CHECK_THROWS_WITH(parse_job_state("done"), Catch::Contains("queued, running, succeeded, failed, cancelled"));
  CHECK_FALSE(jobs.get(9999));
}

TEST_CASE("cancel is immediate for queued jobs and a request for running ones") {
  Database db(":memory:");
  JobStore jobs(db);
  auto queued = jobs.create(json{{"n", 1}});
  auto running = jobs.create(json{{"n", 2}});
  REQUIRE(jobs.mark_running(running, "w"));
  CHECK(jobs.request_cancel(queued) == std::optional<JobState>(JobState::cancelled));
  CHECK(jobs.get(queued)->state == JobState::cancelled);
  CHECK(jobs.request_cancel(running) == std::optional<JobState>(JobState::running));
  CHECK(jobs.get(running)->cancel_requested);
  CHECK(jobs.mark_cancelled(running));
  CHECK(jobs.get(running)->state == JobState::cancelled);
  CHECK_FALSE(jobs.request_cancel(4242));
}

TEST_CASE("job lists filter by state and simulant and page newest first") {
  Database db(":memory:");
  JobStore jobs(db);
  std::vector<std::int64_t> ids;
  for (int i = 0; i < 25; ++i) ids.push_back(jobs.create(json{{"simulant", i % 2 ? "JSC-1A" : "LHS-1"}, {"i", i}}));
  for (int i = 0; i < 5; ++i) REQUIRE(jobs.claim_next_queued("w"));  // the five oldest
  JobQuery q;
  q.state = JobState::queued;
  q.simulant = "LHS-1";
  q.limit = 4;
  std::vector<std::int64_t> seen;
  for (;;) {
    auto page = jobs.list(q);
    for (const auto& j : page.jobs) {
      CHECK(j.state == JobState::queued);
      CHECK(j.simulant == std::optional<std::string>("LHS-1"));
      seen.push_back(j.id);
    }
    if (!page.next) break;
    q.before_id = page.next;
  }
  // LHS-1 are the even i; i = 0, 2, 4 are running, leaving i = 6..24 even: 10 jobs.
  CHECK(seen.size() == 10);
  CHECK(std::is_sorted(seen.rbegin(), seen.rend()));
  CHECK(seen.front() == ids[24]);
  CHECK(seen.back() == ids[6]);
  JobQuery run_q;
  run_q.state = JobState::running;
  CHECK(jobs.list(run_q).jobs.size() == 5);
}

TEST_CASE("jobs left running by a killed server are requeued on restart and run again") {
  test::ScratchDir dir;
  const std::string path = dir.file("jobs.db");
  std::int64_t a = 0, b = 0, c = 0;
  {
    Database db(path);
    JobStore jobs(db);
    a = jobs.create(json{{"n", 1}});
    b = jobs.create(json{{"n", 2}});
    c = jobs.create(json{{"n", 3}});
  }
  pid_t server = fork();
  REQUIRE(server >= 0);
  if (server == 0) {
    Database db(path);
    JobStore jobs(db);
    auto first = jobs.claim_next_queued("server-1");  // a: finishes
    jobs.mark_succeeded(first->id, json{{"ok", true}});
    auto second = jobs.claim_next_queued("server-1");  // b: in progress when the server dies
    jobs.update_progress(second->id, json{{"fraction", 0.5}});
    auto third = jobs.claim_next_queued("server-1");  // c: a cancel arrives, then the server dies
    jobs.request_cancel(third->id);
    raise(SIGKILL);
    _exit(0);
  }
  int status = 0;
  waitpid(server, &status, 0);
  REQUIRE(WIFSIGNALED(status));

  Database db(path);
  JobStore jobs(db);
  CHECK(jobs.get(b)->state == JobState::running);
  CHECK(jobs.requeue_interrupted() == 2);
  CHECK(jobs.get(a)->state == JobState::succeeded);
  CHECK(jobs.get(b)->state == JobState::queued);
  CHECK_FALSE(jobs.get(b)->worker);
  CHECK(jobs.get(c)->state == JobState::cancelled);
  auto again = jobs.claim_next_queued("server-2");
  REQUIRE(again);
  CHECK(again->id == b);
  CHECK(again->attempts == 2);
  CHECK(jobs.requeue_interrupted() == 1);  // a second restart would requeue it again
  CHECK(jobs.requeue_stale(3600.0) == 0);  // fresh heartbeats are not stale
  REQUIRE(jobs.claim_next_queued("server-3"));
  CHECK(jobs.requeue_stale(0.0) == 1);
  CHECK_THROWS_WITH(jobs.requeue_stale(-1.0), Catch::Contains("older_than_s"));
}

TEST_CASE("workers on separate connections never claim the same job") {
  test::ScratchDir dir;
  const std::string path = dir.file("queue.db");
  const int n = 40;
  {
    Database db(path);
    JobStore jobs(db);
    for (int i = 0; i < n; ++i) jobs.create(json{{"i", i}});
  }
  std::mutex m;
  std::vector<std::int64_t> claimed;
  std::vector<std::thread> workers;
  for (int w = 0; w < 4; ++w) {
    workers.emplace_back([&, w] {
      Database db(path);
      JobStore jobs(db);
      while (auto j = jobs.claim_next_queued(std::string("w").append(std::to_string(w)))) {
        std::lock_guard<std::mutex> g(m);
        claimed.push_back(j->id);
      }
    });
  }
  for (auto& t : workers) t.join();
  CHECK(claimed.size() == static_cast<size_t>(n));
  CHECK(std::set<std::int64_t>(claimed.begin(), claimed.end()).size() == static_cast<size_t>(n));
}
