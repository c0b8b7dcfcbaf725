// The HTTP service driven in-process through a real HTTP client (cpp-httplib) on an ephemeral
// port, with the real engine behind the run cache.
#include <fstream>
#include <set>

#include "db/database.hpp"
#include "db/job_store.hpp"
#include "db/run_store.hpp"
#include "engine/core/version.hpp"
#include "engine/experiments/experiment.hpp"
#include "service_test_support.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {

std::size_t stored_runs(const std::string& db_path) {
  Database db(db_path);
  return RunStore(db).count(RunQuery{});
}


}  // namespace

TEST_CASE("health version and metrics with 404 and 405 as JSON errors", "[service]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  json h = s.get_json("/v1/health");
  CHECK(h["status"] == "ok");
  CHECK(h["workers"] == 1);
  CHECK(h["jobs_queued"] == 0);
  json v = s.get_json("/v1/version");
  CHECK(v["engine_version"] == kEngineVersion);
  CHECK(v["api"] == "v1");
  CHECK(v["schema_version"] == Database::latest_schema_version());
  CHECK(std::find(v["experiments"].begin(), v["experiments"].end(), "box_settle") != v["experiments"].end());

  require_error(s.get("/v1/nothing-here"), 404, "");
  auto r = s.client->Put("/v1/jobs", s.auth(), "{}", "application/json");
  require_error(r, 405, "");
  CHECK(r->get_header_value("Allow") == "POST, GET");
  require_error(s.client->Delete("/v1/runs", s.auth()), 405, "");

  auto m = s.get("/metrics");
  REQUIRE(m);
  CHECK(m->status == 200);
  CHECK(m->get_header_value("Content-Type").rfind("text/plain", 0) == 0);
  CHECK(metric(m->body, "regocal_jobs{state=\"queued\"}") == 0.0);
  CHECK(metric(m->body, "regocal_cache_hits_total") == 0.0);
  CHECK(metric(m->body, "regocal_evaluation_seconds_count") == 0.0);
}

TEST_CASE("docs/openapi.json documents exactly the routes the server answers", "[service]") {
  json doc = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/docs/openapi.json");
  REQUIRE(doc["openapi"].get<std::string>().rfind("3.", 0) == 0);
  std::set<std::pair<std::string, std::string>> documented;
  for (auto p = doc["paths"].begin(); p != doc["paths"].end(); ++p) {
    for (auto op = p.value().begin(); op != p.value().end(); ++op) {
      if (op.key() == "parameters") continue;
      std::string method = op.key();
      for (auto& c : method) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      documented.insert({method, p.key()});
      // Every operation documents its responses and, when it writes, the bearer token.
      INFO(method << " " << p.key());
      CHECK(op.value().contains("responses"));
      CHECK(op.value().contains("operationId"));
      if (method != "GET") CHECK(op.value().contains("security"));
    }
  }
  ScratchDir dir;
  http::ServerOptions o;
  o.db_path = dir.file("store.db");
  http::Server server(o);
  std::set<std::pair<std::string, std::string>> served;
  for (const auto& r : server.routes()) served.insert(r);
  CHECK(served == documented);
  CHECK(served.size() == 27);
}

TEST_CASE("a job runs to a result and an identical resubmission is served from the cache", "[service]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  TestServer s(db);
  auto r = s.post("/v1/jobs", tiny_job(3));
  REQUIRE(r);
  INFO(r->body);
  REQUIRE(r->status == 202);
  json accepted = json::parse(r->body);
  const std::string url = accepted["url"];
  CHECK(url == "/v1/jobs/" + std::to_string(accepted["id"].get<long>()));
  CHECK(r->get_header_value("Location") == url);

  json done = s.wait_for(url, {"succeeded", "failed", "cancelled"});
  INFO(done.dump());
  REQUIRE(done["state"] == "succeeded");
  const json& result = done["result"];
  // budget 3 = 2 loop points + the check evaluation (which may coincide with a loop point).
  const int simulated = result["evaluations_simulated"];
  CHECK(simulated >= 2);
  CHECK(simulated <= 3);
  CHECK(result["evaluations_cached"] == 0);
  const double mu = result["parameters"]["sliding_friction"]["value"];
  CHECK(mu >= 0.1);
  CHECK(mu <= 0.9);
  CHECK(done["progress"]["evaluations_budget"] == 3);
  CHECK(done["progress"]["evaluations_done"] == simulated);
  // Done: no time left, though the budget-based estimate would still see some.
  CHECK(done["progress"]["stage"] == "done");
  CHECK(done["progress"]["time_left_s"] == 0.0);
  CHECK(stored_runs(db) == static_cast<std::size_t>(simulated));
  // The plots the CLI would write beside result.json are served by name, not inlined in the job.
  CHECK_FALSE(result.contains("plot_svgs"));
  REQUIRE(result["plots"].is_array());
  REQUIRE(std::find(result["plots"].begin(), result["plots"].end(), json("misfit.svg")) != result["plots"].end());
  for (const auto& name : result["plots"]) {
    auto plot = s.get(url + "/plots/" + name.get<std::string>());
    REQUIRE(plot);
    CHECK(plot->status == 200);
    CHECK(plot->get_header_value("Content-Type") == "image/svg+xml");
    CHECK(plot->body.find("<svg") != std::string::npos);
  }
  require_error(s.get(url + "/plots/nope.svg"), 404, "name");

  // The same spec again: every evaluation comes from the run cache.
  auto r2 = s.post("/v1/jobs", tiny_job(3));
  REQUIRE(r2);
  REQUIRE(r2->status == 202);
  json again = s.wait_for(json::parse(r2->body)["url"], {"succeeded", "failed", "cancelled"});
  INFO(again.dump());
  REQUIRE(again["state"] == "succeeded");
  CHECK(again["result"]["evaluations_simulated"] == 0);
  CHECK(again["result"]["evaluations_cached"] == simulated);
  CHECK(again["result"]["parameters"]["sliding_friction"]["value"].get<double>() == Approx(mu).epsilon(1e-12));
  CHECK(stored_runs(db) == static_cast<std::size_t>(simulated));

  std::string m = s.get("/metrics")->body;
  CHECK(metric(m, "regocal_dem_evaluations_total{outcome=\"ok\"}") == simulated);
  CHECK(metric(m, "regocal_cache_misses_total") == simulated);
  CHECK(metric(m, "regocal_cache_hits_total") == simulated);
  CHECK(metric(m, "regocal_evaluation_seconds_count") == simulated);
  CHECK(metric(m, "regocal_jobs{state=\"succeeded\"}") == 2.0);

  // Listing: both jobs, newest first, filtered by state and simulant, paged.
  json page = s.get_json("/v1/jobs?limit=1");
  REQUIRE(page["jobs"].size() == 1);
  CHECK(page["jobs"][0]["id"] == json::parse(r2->body)["id"]);
  CHECK_FALSE(page["jobs"][0].contains("result"));
  REQUIRE(page["next"].is_string());
  json page2 = s.get_json("/v1/jobs?limit=1&after=" + page["next"].get<std::string>());
  REQUIRE(page2["jobs"].size() == 1);
  CHECK(page2["jobs"][0]["id"] == accepted["id"]);
  CHECK(page2["next"].is_null());
  CHECK(s.get_json("/v1/jobs?state=succeeded&simulant=test-simulant")["jobs"].size() == 2);
  CHECK(s.get_json("/v1/jobs?simulant=MGS-1")["jobs"].empty());
  CHECK(s.get_json("/v1/jobs?state=queued")["jobs"].empty());
  require_error(s.get("/v1/jobs?state=done"), 400, "state");
  // A succeeded job cannot be cancelled.
  require_error(s.del(url), 409, "id");
  CHECK(s.get_json(url)["state"] == "succeeded");
}

TEST_CASE("cancel stops a queued job at once and a running job at its next evaluation boundary", "[service]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  TestServer s(db);  // one worker: the second job waits in the queue
  auto a = s.post("/v1/jobs", tiny_job(40, "test-simulant", 0.3, 0.9));
  auto b = s.post("/v1/jobs", tiny_job(5, "other"));
  REQUIRE(a);
  REQUIRE(b);
  REQUIRE(a->status == 202);
  REQUIRE(b->status == 202);
  const std::string url_a = json::parse(a->body)["url"], url_b = json::parse(b->body)["url"];

  s.wait_until(url_a, [](const json& j) { return j["state"] == "running" && j["progress"].is_object() && j["progress"]["evaluations_done"] >= 1; });
  auto cb = s.del(url_b);
  REQUIRE(cb);
  CHECK(cb->status == 200);
  CHECK(json::parse(cb->body)["state"] == "cancelled");

  auto ca = s.del(url_a);
  REQUIRE(ca);
  INFO(ca->body);
  CHECK(ca->status == 202);
  CHECK(json::parse(ca->body)["cancel_requested"] == true);
  json ended = s.wait_for(url_a, {"cancelled", "succeeded", "failed"});
  INFO(ended.dump());
  CHECK(ended["state"] == "cancelled");
  // Its finished evaluations stay in the cache; it stopped long before the budget.
  const std::size_t runs = stored_runs(db);
  CHECK(runs >= 1);
  CHECK(runs < 40);
  CHECK(runs >= static_cast<std::size_t>(ended["progress"]["evaluations_simulated"].get<int>()));
  // The progress also counts failed runs and the DEM runs of the batch in flight.
  CHECK(ended["progress"]["evaluations_failed"] == 0);
  CHECK(ended["progress"]["evaluations_in_flight"].is_number_integer());
  CHECK(s.get_json(url_b)["state"] == "cancelled");
  CHECK(stored_runs(db) == runs);  // nothing ran after the cancel

  // Cancelling again is harmless (DELETE is idempotent); an unknown job is 404.
  auto again = s.del(url_a);
  REQUIRE(again);
  CHECK(again->status == 200);
  CHECK(json::parse(again->body)["state"] == "cancelled");
  require_error(s.del("/v1/jobs/999"), 404, "id");
}

TEST_CASE("bad requests get a 4xx naming the field and the server keeps serving", "[service]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"), "s3cret-token", 64 * 1024);
  auto alive = [&] { CHECK(s.get_json("/v1/health")["status"] == "ok"); };
  const std::string good = tiny_job(3).dump();

  // Missing and wrong token.
  require_error(s.client->Post("/v1/jobs", good, "application/json"), 401, "Authorization");
  alive();
  require_error(s.client->Post("/v1/jobs", {{"Authorization", "Bearer s3cret-tokem"}}, good, "application/json"), 401, "Authorization");
  require_error(s.client->Post("/v1/jobs", {{"Authorization", "Basic s3cret-token"}}, good, "application/json"), 401, "Authorization");
  require_error(s.client->Delete("/v1/jobs/1"), 401, "Authorization");
  alive();

  // Malformed JSON, wrong media type, huge body.
  require_error(s.client->Post("/v1/jobs", s.auth(), "{\"name\": ", "application/json"), 400, "");
  require_error(s.client->Post("/v1/jobs", s.auth(), good, "text/plain"), 415, "Content-Type");
  alive();
  std::string huge = "{\"name\": \"" + std::string(100 * 1024, 'x') + "\"}";
  auto big = s.client->Post("/v1/simulations", s.auth(), huge, "application/json");
  REQUIRE(big);
  CHECK(big->status == 413);
  CHECK(json::parse(big->body)["error"]["status"] == 413);
  alive();

  // Wrong types, out of range, unknown fields, refused config_file, over the server's limits.
  json j = tiny_job(3);
  j["budget"] = "many";
  require_error(s.post("/v1/jobs", j), 400, "budget");
  j = tiny_job(500);
  require_error(s.post("/v1/jobs", j), 400, "budget");
  j = tiny_job(3);
  j["targets"][0]["sigma"] = -1.0;
  require_error(s.post("/v1/jobs", j), 400, "targets[0].sigma");
  j = tiny_job(3);
  j["colour"] = "blue";
  require_error(s.post("/v1/jobs", j), 400, "colour");
  j = tiny_job(3);
  j["experiments"]["settle"] = {{"config_file", "/etc/passwd"}};
  require_error(s.post("/v1/jobs", j), 400, "experiments.settle.config_file");
  j = tiny_job(3);
  j["experiments"]["settle"]["particles"]["count"] = 50000;
  require_error(s.post("/v1/jobs", j), 400, "experiments.settle.particles.count");
  j = tiny_job(3);
  j["parameters"][0]["keys"][0]["key"] = "particles.count";
  j["parameters"][0]["bounds"] = {100, 30000};
  require_error(s.post("/v1/jobs", j), 400, "experiments.settle.particles.count");
  json c = tiny_settle_config();
  // 2 seeds x 90 s: over the 120 s of simulated time allowed per evaluation.
  c["settle"]["max_time_s"] = 90.0;
  c["replicates"] = {{"count", 2}};
  require_error(s.post("/v1/simulations", c), 400, "settle.max_time_s");
  c = tiny_settle_config();
  c["particles"]["count"] = "sixty";
  require_error(s.post("/v1/simulations", c), 400, "particles.count");
  c = tiny_settle_config();
  c["pairs"]["regolith-regolith"]["restitution"] = 1.5;
  require_error(s.post("/v1/simulations", c), 400, "pairs.regolith-regolith.restitution");
  require_error(s.post("/v1/simulations", json::array({1, 2})), 400, "");
  require_error(s.post("/v1/simulants", {{"name", "bad name!"}, {"data", json::object()}}), 400, "name");
  require_error(s.post("/v1/simulants", {{"name", "X"}, {"data", 3}}), 400, "data");
  alive();

  // Query parameters and ids.
  require_error(s.get("/v1/runs?limit=0"), 400, "limit");
  require_error(s.get("/v1/runs?colour=blue"), 400, "colour");
  require_error(s.get("/v1/runs?since=yesterday"), 400, "since");
  require_error(s.get("/v1/jobs/abc"), 400, "id");
  require_error(s.get("/v1/jobs/42"), 404, "id");
  require_error(s.get("/v1/simulations/42"), 404, "id");
  require_error(s.get("/v1/runs/zz"), 400, "key");
  require_error(s.get("/v1/simulants/nobody"), 404, "name");
  alive();

  // Nothing was queued by any of it.
  CHECK(s.get_json("/v1/health")["jobs_queued"] == 0);
  CHECK(s.get_json("/v1/jobs")["jobs"].empty());
}

TEST_CASE("simulations answer 202 with an id when new and 200 from the cache afterwards", "[service]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  json config = tiny_settle_config(0.3);
  auto r = s.post("/v1/simulations", config);
  REQUIRE(r);
  INFO(r->body);
  REQUIRE(r->status == 202);
  json accepted = json::parse(r->body);
  const std::string key = accepted["key"];
  CHECK(key == run_key(canonical_form(config)));
  json done = s.wait_for(accepted["url"], {"succeeded", "failed"});
  INFO(done.dump());
  REQUIRE(done["state"] == "succeeded");
  CHECK(done["key"] == key);
  CHECK(done["cached"] == false);
  CHECK(done["result"]["particles"] == 60);
  const double phi = done["result"]["packing_fraction"];
  CHECK(phi > 0.05);
  CHECK(phi < 0.74);  // below the densest sphere packing

  auto again = s.post("/v1/simulations", config);
  REQUIRE(again);
  CHECK(again->status == 200);
  json cached = json::parse(again->body);
  CHECK(cached["cached"] == true);
  CHECK(cached["key"] == key);
  CHECK(cached["result"]["packing_fraction"].get<double>() == Approx(phi).epsilon(1e-15));
  // The run is listed and retrievable by key or prefix.
  json run = s.get_json("/v1/runs/" + key.substr(0, 10));
  CHECK(run["key"] == key);
  CHECK(run["inputs"]["pairs"]["regolith-regolith"]["sliding_friction"].get<double>() == Approx(0.3));
  // A simulation is not a calibration job.
  require_error(s.get("/v1/jobs/" + std::to_string(accepted["id"].get<long>())), 404, "id");
}

TEST_CASE("runs listing with filters and keyset pages and CSV", "[service]") {
  ScratchDir dir;
  const std::string db_path = dir.file("store.db");
  std::vector<std::string> keys;
  {
    // Listing fixtures straight into the store: canonical forms of real configs; the results are
    // placeholders (the listing does not read them), marked as such.
    Database db(db_path);
    RunStore store(db);
    for (int i = 0; i < 7; ++i) {
      json canonical = canonical_form(tiny_settle_config(0.1 + 0.1 * i));
      REQUIRE(store.insert(canonical, {{"listing_fixture", true}, {"index", i}}, 0.01 * i));
      keys.push_back(run_key(canonical));
    }
  }
  TestServer s(db_path);
  std::set<std::string> seen;
  std::string next;
  int pages = 0;
  do {
    json page = s.get_json("/v1/runs?limit=3" + (next.empty() ? std::string() : "&after=" + next));
    ++pages;
    for (const auto& r : page["runs"]) {
      CHECK_FALSE(r.contains("inputs"));
      seen.insert(r["key"].get<std::string>());
    }
    next = page["next"].is_string() ? page["next"].get<std::string>() : "";
  } while (!next.empty() && pages < 10);
  CHECK(pages == 3);
  CHECK(seen == std::set<std::string>(keys.begin(), keys.end()));

  // sliding friction 0.1 .. 0.7: the range [0.25, 0.45] holds 0.3 and 0.4.
  json ranged = s.get_json("/v1/runs?full=true&param=pairs.regolith-regolith.sliding_friction=0.25:0.45");
  REQUIRE(ranged["runs"].size() == 2);
  for (const auto& r : ranged["runs"]) {
    double mu = r["inputs"]["pairs"]["regolith-regolith"]["sliding_friction"];
    CHECK(mu >= 0.25);
    CHECK(mu <= 0.45);
  }
  CHECK(s.get_json("/v1/runs?experiment=box_settle")["runs"].size() == 7);
  CHECK(s.get_json("/v1/runs?experiment=repose")["runs"].empty());
  CHECK(s.get_json("/v1/runs?since=2000-01-01&until=2000-01-02")["runs"].empty());

  auto csv = s.get("/v1/runs?result=index&input=pairs.regolith-regolith.sliding_friction", {{"Accept", "text/csv"}});
  REQUIRE(csv);
  REQUIRE(csv->status == 200);
  CHECK(csv->get_header_value("Content-Type").rfind("text/csv", 0) == 0);
  std::istringstream lines(csv->body);
  std::string header, line;
  std::getline(lines, header);
  CHECK(header.find("key") == 0);
  CHECK(header.find("pairs.regolith-regolith.sliding_friction") != std::string::npos);
  CHECK(header.find("index") != std::string::npos);
  int rows = 0;
  while (std::getline(lines, line)) {
    if (!line.empty()) ++rows;
  }
  CHECK(rows == 7);
  require_error(s.get("/v1/runs?after=abc", {{"Accept", "text/csv"}}), 400, "after");
  require_error(s.get("/v1/runs/" + std::string(64, 'f')), 404, "key");
}

TEST_CASE("simulants are created with measurements and listed and a second create is 409", "[service]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  json body = {{"name", "MGS-1"},
               {"data", {{"particle_density_kg_m3", 2700.0}}},
               {"source", "test fixture"},
               {"measurements",
                {{{"dataset", "lab-a"}, {"observable", "angle_of_repose"}, {"value", 37.5}, {"uncertainty", 1.0}, {"unit", "deg"}},
                 {{"dataset", "lab-a"}, {"observable", "bulk_density"}, {"conditions", {{"state", "loose"}}}, {"value", 1290.0}, {"unit", "kg_m3"}}}}};
  auto r = s.post("/v1/simulants", body);
  REQUIRE(r);
  INFO(r->body);
  REQUIRE(r->status == 201);
  CHECK(r->get_header_value("Location") == "/v1/simulants/MGS-1");
  json got = s.get_json("/v1/simulants/MGS-1");
  CHECK(got["data"]["particle_density_kg_m3"].get<double>() == Approx(2700.0));
  REQUIRE(got["measurements"].size() == 2);
  CHECK(got["measurements"][0]["value"].get<double>() == Approx(37.5));
  CHECK(got["measurements"][1]["conditions"]["state"] == "loose");
  json list = s.get_json("/v1/simulants");
  REQUIRE(list["simulants"].size() == 1);
  CHECK(list["simulants"][0]["name"] == "MGS-1");
  require_error(s.post("/v1/simulants", body), 409, "name");
  // A bad measurement stores nothing (simulant and measurements go in together).
  json bad = body;
  bad["name"] = "JSC-2A";
  bad["measurements"][1]["uncertainty"] = -2.0;
  require_error(s.post("/v1/simulants", bad), 400, "measurements[1].uncertainty");
  require_error(s.get("/v1/simulants/JSC-2A"), 404, "name");
}

TEST_CASE("a stopped server requeues its running job and the next one resumes it without repeating an evaluation", "[service]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  std::string url;
  std::size_t runs_before = 0;
  {
    TestServer s(db);
    auto r = s.post("/v1/jobs", tiny_job(12, "test-simulant", 0.3, 0.9));
    REQUIRE(r);
    REQUIRE(r->status == 202);
    url = json::parse(r->body)["url"].get<std::string>();
    // The initial design is one batch; stop once the one-at-a-time search has begun.
    s.wait_until(url, [](const json& j) { return j["progress"].is_object() && j["progress"]["stage"] == "search"; });
    s.server->stop();  // what SIGTERM does: the evaluation in flight finishes, the job is requeued
    runs_before = stored_runs(db);
    Database d(db);
    auto job = JobStore(d).get(std::stoll(url.substr(url.rfind('/') + 1)));
    REQUIRE(job);
    CHECK(job->state == JobState::queued);
    CHECK(job->attempts == 1);
  }
  CHECK(runs_before >= 2);
  CHECK(runs_before < 12);
  TestServer s2(db);
  json done = s2.wait_for(url, {"succeeded", "failed", "cancelled"});
  INFO(done.dump());
  REQUIRE(done["state"] == "succeeded");
  CHECK(done["attempts"] == 2);
  const int simulated = done["result"]["evaluations_simulated"], cached = done["result"]["evaluations_cached"];
  // Everything the first server finished came from the cache; each distinct run was simulated once.
  CHECK(cached == static_cast<int>(runs_before));
  CHECK(stored_runs(db) == static_cast<std::size_t>(simulated + cached));
}

TEST_CASE("job progress is there from the start and every commit is synchronous=FULL", "[service]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  TestServer s(db);
  // One evaluation simulates 100 s: minutes before the first batch ends.
  auto r = s.post("/v1/jobs", tiny_job(3, "progress", 100.0, 0.9));
  REQUIRE(r);
  REQUIRE(r->status == 202);
  const std::string url = json::parse(r->body)["url"];
  json j = s.wait_until(url, [](const json& x) { return x["state"] == "running" && x["progress"].is_object(); }, 20.0);
  INFO(j.dump());
  CHECK(j["progress"]["evaluations_budget"] == 3);
  CHECK(j["progress"]["evaluations_done"] == 0);
  CHECK(j["progress"]["time_left_s"].is_null());  // unknown until an evaluation has finished
  CHECK(stored_runs(db) == 0);                      // so it is there before the first evaluation ends
  REQUIRE(s.del(url)->status == 202);
  s.wait_for(url, {"cancelled"}, 10.0);

  // Within a batch: each DEM run shows as it finishes (3 seeds of ~2 s each per evaluation),
  // before the batch, and with it evaluations_done, ends.
  json rep = tiny_job(3, "progress", 2.0, 0.9);
  rep["experiments"]["settle"]["replicates"] = {{"count", 3}};
  auto r2 = s.post("/v1/jobs", rep);
  REQUIRE(r2);
  REQUIRE(r2->status == 202);
  const std::string url2 = json::parse(r2->body)["url"];
  json k = s.wait_until(url2, [](const json& x) { return x["progress"].is_object() && x["progress"].value("dem_runs_finished", 0) >= 1; }, 60.0);
  INFO(k.dump());
  CHECK(k["progress"]["evaluations_done"] == 0);
  REQUIRE(s.del(url2)->status == 202);
  s.wait_for(url2, {"cancelled"}, 10.0);

  Database d(db);
  Statement st(d, "PRAGMA synchronous");
  st.step();
  CHECK(st.int64(0) == 2);  // FULL
}

TEST_CASE("the web page and its files are served with a same-origin policy", "[service]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  auto page = s.get("/");
  REQUIRE(page);
  CHECK(page->status == 200);
  CHECK(page->get_header_value("Content-Type").rfind("text/html", 0) == 0);
  CHECK(page->body.find("/web/app.js") != std::string::npos);
  const std::string csp = page->get_header_value("Content-Security-Policy");
  CHECK(csp.find("script-src 'self'") != std::string::npos);
  CHECK(csp.find("frame-ancestors 'none'") != std::string::npos);
  auto js = s.get("/web/app.js");
  REQUIRE(js);
  CHECK(js->status == 200);
  CHECK(js->get_header_value("Content-Type").rfind("text/javascript", 0) == 0);
  // The token is kept in memory only: the page never writes it to storage or a cookie.
  CHECK(js->body.find("localStorage.") == std::string::npos);
  CHECK(js->body.find("sessionStorage.") == std::string::npos);
  CHECK(js->body.find("document.cookie") == std::string::npos);
  CHECK(s.get("/web/style.css")->status == 200);
  require_error(s.get("/web/nope.js"), 404, "file");
  require_error(s.get("/web/..%2Fserver.cpp"), 404, "");  // decoded to a second segment: no route
}
