// Admission by cost: a run's particles x steps estimated from its config (the engine's
// estimate_run_cost, nothing set up), work over the limit refused naming the field that drives it,
// and runs in flight stopped at their next step when cancelled.
#include "db/database.hpp"
#include "db/run_store.hpp"
#include "engine/experiments/experiment.hpp"
#include "service/http/limits.hpp"
#include "service_test_support.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {

const std::string kRoot = REGOCAL_SOURCE_DIR;

std::size_t runs_in(const std::string& db_path) {
  Database db(db_path);
  return RunStore(db).count(RunQuery{});
}

// The box: 20,000 grains of r = 1 um, E = 1e13 Pa, 19 s: dt ~ 3e-13 s, ~1e18 particle-steps.
json micro_grain_box() {
  json c = tiny_settle_config();
  c["materials"]["regolith"]["youngs_modulus_Pa"] = 1e13;
  c["particles"]["count"] = 20000;
  c["particles"]["size_distribution"] = {{"kind", "uniform"}, {"min_radius_m", 1e-6}, {"max_radius_m", 1e-6}};
  c["settle"]["max_time_s"] = 19.0;
  return c;
}

}  // namespace

TEST_CASE("the cost estimate is what the run does", "[service][admission]") {
  json c = tiny_settle_config();
  RunCost cost = estimate_run_cost(c);
  CHECK(cost.particles == 60);
  CHECK(cost.particles_field == "particles.count");
  CHECK(cost.max_simulated_s == Approx(0.05));
  RunContext one_thread;
  one_thread.threads = 1;
  Evaluation e = EngineEvaluator().evaluate(c, one_thread);
  CHECK(e.result["particles"] == cost.particles);
  CHECK(e.result["time_step_s"].get<double>() == Approx(cost.time_step_s).epsilon(1e-12));
  CHECK(e.result["steps"].get<double>() <= cost.max_steps() + 1);

  // Pin-on-disc derives its count from the cell: the estimate sees it without building the cell.
  json pin = load_json_file(kRoot + "/configs/experiments/pin_on_disc_quick.json");
  RunCost p = estimate_run_cost(pin);
  CHECK(p.particles_field == "cell.layer_thickness_diameters");
  CHECK(p.particles > 100);
  pin["cell"]["layer_thickness_diameters"] = 8.0;  // twice the layer: twice the grains
  CHECK(static_cast<double>(estimate_run_cost(pin).particles) == Approx(2.0 * p.particles).epsilon(0.01));
  // Fill and settle are capped at 0.15 s each, the slide is 0.01 m at 0.1 m/s = 0.1 s.
  CHECK(p.max_simulated_s == Approx(0.4));
  CHECK(p.longest_stage_field == "settle.max_time_s");

  // Every shipped config fits the default limits (so the shipped jobs can be submitted).
  for (const std::string name : {"box_settle", "repose_quick", "pin_on_disc_quick", "pin_on_disc_lms1_quick", "repose_standard",
                                 "pin_on_disc_standard"}) {
    INFO(name);
    json cfg = load_json_file(kRoot + "/configs/experiments/" + name + ".json");
    http::EvaluationCost k = http::evaluation_cost(canonical_run_form(cfg));
    INFO(k.run.particles << " particles x " << k.run.max_steps() << " steps x " << k.seeds << " seeds = " << k.particle_steps());
    CHECK(k.particle_steps() < http::RequestLimits{}.max_particle_steps);
  }
}

TEST_CASE("work that cannot finish is refused with its estimate, naming the field", "[service][admission]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  // Micro grains: the particle count is allowed, the steps are not.
  auto r = s.post("/v1/simulations", micro_grain_box());
  require_error(r, 400, "particles.size_distribution");
  const std::string msg = json::parse(r->body)["error"]["message"];
  CHECK(msg.find("particle-steps") != std::string::npos);
  CHECK(msg.find("20000 particles") != std::string::npos);

  // A pin layer far above the particle cap: refused on the field its count comes from.
  json pin = load_json_file(kRoot + "/configs/experiments/pin_on_disc_quick.json");
  pin["cell"]["layer_thickness_diameters"] = 50.0;
  pin["pin"]["slice_width_diameters"] = 200.0;
  r = s.post("/v1/simulations", pin);
  require_error(r, 400, "cell.layer_thickness_diameters");
  CHECK(json::parse(r->body)["error"]["message"].get<std::string>().find("computed from the geometry") != std::string::npos);

  // In a job, anchored at the experiment.
  json j = tiny_job(3);
  j["experiments"]["settle"] = micro_grain_box();
  require_error(s.post("/v1/jobs", j), 400, "experiments.settle.particles.size_distribution");
  CHECK(s.get_json("/v1/jobs")["jobs"].empty());
}

TEST_CASE("a running simulation is cancelled at its next step and nothing is stored", "[service][admission]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  TestServer s(db);
  const std::string url = start_long_simulation(s);
  auto t0 = std::chrono::steady_clock::now();
  auto d = s.del(url);
  REQUIRE(d);
  CHECK(d->status == 202);
  json done = s.wait_for(url, {"cancelled", "failed", "succeeded"}, 10.0);
  CHECK(done["state"] == "cancelled");
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 5.0);
  CHECK(runs_in(db) == 0);
  auto again = s.del(url);  // idempotent
  REQUIRE(again);
  CHECK(again->status == 200);
}

TEST_CASE("a run over the wall-clock limit fails naming the limit and a running diagnosis is cancelled", "[service][admission]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  http::ServerOptions o;
  o.db_path = db;
  o.workers = 1;
  o.threads_per_job = 1;
  o.token = "test-token";
  o.idle_poll_s = 0.05;
  o.limits.max_wall_s = 1.0;
  http::Server server(o);
  server.start();
  httplib::Client c("127.0.0.1", server.port());
  httplib::Headers auth = {{"Authorization", "Bearer test-token"}};
  json config = tiny_settle_config();
  config["settle"]["max_time_s"] = 100.0;  // minutes of wall time
  config["settle"]["kinetic_energy_per_particle_J"] = 1e-30;
  auto r = c.Post("/v1/simulations", auth, config.dump(), "application/json");
  REQUIRE(r);
  REQUIRE(r->status == 202);
  const std::string url = json::parse(r->body)["url"];
  const auto t0 = std::chrono::steady_clock::now();
  json j;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10)) {
    j = json::parse(c.Get(url)->body);
    if (j["state"] != "queued" && j["state"] != "running") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  INFO(j.dump());
  CHECK(j["state"] == "failed");
  CHECK(j["error"].get<std::string>().find("wall-clock limit of 1 s") != std::string::npos);
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 5.0);
  CHECK(runs_in(db) == 0);
  server.stop();

  // A diagnosis is cancelled like a job: DELETE /v1/diagnoses/{id}.
  TestServer s(dir.file("store2.db"));
  json job = tiny_job(3, "test-simulant", 100.0, 0.9);
  json diagnosis = {{"name", "long gap"}, {"job", job}, {"incumbent", {{"sliding_friction", 0.5}}}, {"seeds", 5},
                    {"effects", {"rolling_resistance"}}, {"max_refits", 0}};
  auto d = s.post("/v1/diagnoses", diagnosis);
  REQUIRE(d);
  INFO(d->body);
  REQUIRE(d->status == 202);
  const std::string durl = json::parse(d->body)["url"];
  s.wait_until(durl, [](const json& x) { return x["state"] == "running"; }, 20.0);
  auto del = s.del(durl);
  REQUIRE(del);
  CHECK(del->status == 202);
  CHECK(s.wait_for(durl, {"cancelled", "failed", "succeeded"}, 10.0)["state"] == "cancelled");
  require_error(s.del("/v1/diagnoses/999"), 404, "id");
}
