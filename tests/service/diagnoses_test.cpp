// POST /v1/diagnoses and GET /v1/diagnoses/{id}: a model-gap diagnosis queued like a job, run by
// the worker pool with the real engine behind the run cache.
#include "db/database.hpp"
#include "db/run_store.hpp"
#include "optimizer/diagnosis/diagnosis_markdown.hpp"
#include "service_test_support.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {

// The tiny settle job as the base model, with its incumbent given (no base calibration) and one
// engine-level effect, no refits: 5 seeds + 5 for the friction Jacobian + 5 for the effect's.
json tiny_diagnosis(double incumbent = 0.5) {
  json job = tiny_job(4);
  return {{"name", "tiny settle gap"},
          {"simulant", "test-simulant"},
          {"job", job},
          {"incumbent", {{"sliding_friction", incumbent}}},
          {"seeds", 5},
          {"effects", {"rolling_resistance"}},
          {"max_refits", 0}};
}


}  // namespace

TEST_CASE("a diagnosis runs in the worker pool through the run cache and is read back", "[service][diagnosis]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  auto r = s.post("/v1/diagnoses", tiny_diagnosis());
  REQUIRE(r);
  INFO(r->body);
  REQUIRE(r->status == 202);
  json sub = json::parse(r->body);
  const std::string url = sub["url"].get<std::string>();
  CHECK(url == "/v1/diagnoses/" + std::to_string(sub["id"].get<long>()));
  CHECK(r->get_header_value("Location") == url);

  json d = s.wait_for(url, {"succeeded", "failed"}, 300.0);
  INFO(d.dump());
  REQUIRE(d["state"] == "succeeded");
  CHECK(d["name"] == "tiny settle gap");
  CHECK(d["spec"]["effects"][0] == "rolling_resistance");
  // The last progress report: its stage's runs and time left (a stage of a known plan: the 5-seed
  // Jacobian of the one effect, all 5 runs done, 0 s left), and the time so far.
  const json& pr = d["progress"];
  CHECK(pr["elapsed_s"].get<double>() >= 0.0);
  CHECK(pr["stage_runs_planned"] == 5);
  CHECK(pr["stage_runs_done"] == 5);
  CHECK(pr["stage_time_left_s"] == 0.0);
  const json& res = d["result"];
  REQUIRE(res["gap_map"]["targets"].size() == 1);
  const json& t = res["gap_map"]["targets"][0];
  // sigma_total adds the seed scatter of 5 runs to the 0.02 measurement sigma.
  CHECK(t["sigma_total"].get<double>() >= 0.02);
  CHECK(t["z"].get<double>() == Approx((t["measured"].get<double>() - t["simulated"].get<double>()) / t["sigma_total"].get<double>()).epsilon(1e-9));
  REQUIRE(res["effects"].size() == 1);
  CHECK(res["effects"][0]["name"] == "rolling_resistance");
  CHECK(res["effects"][0]["absorbed_fraction"].get<double>() >= 0.0);
  CHECK(res["effects"][0]["absorbed_fraction"].get<double>() <= 1.0);
  CHECK_FALSE(res["effects"][0]["accepted"].get<bool>());
  CHECK(res["evaluations"] == 15);
  CHECK(res["cached"] == 0);
  // The plots `regocal diagnose` writes, served by file name and not inlined in the report.
  CHECK_FALSE(res.contains("plot_svgs"));
  REQUIRE(res["plots"].is_object());
  CHECK(res["plots"]["residual_map"] == "residual_map.svg");
  for (const auto& [name, file] : res["plots"].items()) {
    auto plot = s.get(url + "/plots/" + file.get<std::string>());
    REQUIRE(plot);
    CHECK(plot->status == 200);
    CHECK(plot->body.find("<svg") != std::string::npos);
  }
  require_error(s.get(url + "/plots/nope.svg"), 404, "name");

  // The same diagnosis again: every evaluation comes from the run cache.
  auto r2 = s.post("/v1/diagnoses", tiny_diagnosis());
  REQUIRE(r2);
  REQUIRE(r2->status == 202);
  json d2 = s.wait_for(json::parse(r2->body)["url"].get<std::string>(), {"succeeded", "failed"}, 300.0);
  REQUIRE(d2["state"] == "succeeded");
  CHECK(d2["result"]["evaluations"] == 15);
  CHECK(d2["result"]["cached"] == 15);
  CHECK(d2["result"]["gap_map"]["targets"][0]["simulated"] == res["gap_map"]["targets"][0]["simulated"]);

  // A diagnosis is not a calibration job: /v1/jobs/{id} does not show it, and the other way round.
  require_error(s.get("/v1/jobs/" + std::to_string(sub["id"].get<long>())), 404, "id");
  auto jr = s.post("/v1/jobs", tiny_job(1));
  REQUIRE(jr);
  REQUIRE(jr->status == 202);
  require_error(s.get("/v1/diagnoses/" + std::to_string(json::parse(jr->body)["id"].get<long>())), 404, "id");

  // The list holds the two diagnoses (newest first) and not the job; the report is the CLI's report.md.
  json list = s.get_json("/v1/diagnoses");
  REQUIRE(list["diagnoses"].size() == 2);
  CHECK(list["diagnoses"][1]["id"] == sub["id"]);
  CHECK(list["diagnoses"][1]["name"] == "tiny settle gap");
  CHECK_FALSE(list["diagnoses"][1].contains("result"));
  auto md = s.get(url + "/report.md");
  REQUIRE(md);
  CHECK(md->status == 200);
  CHECK(md->get_header_value("Content-Type").rfind("text/markdown", 0) == 0);
  CHECK(md->body == diagnosis_markdown(res));
  require_error(s.get("/v1/diagnoses/999/report.md"), 404, "id");
}

TEST_CASE("diagnosis submissions are authorised and validated like jobs", "[service][diagnosis]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  auto unauth = s.client->Post("/v1/diagnoses", tiny_diagnosis().dump(), "application/json");
  require_error(unauth, 401, "Authorization");

  json a = tiny_diagnosis();
  a.erase("job");
  a["job_file"] = "job.json";
  require_error(s.post("/v1/diagnoses", a), 400, "job_file");

  json b = tiny_diagnosis();
  b["effects"] = {"angularity"};
  require_error(s.post("/v1/diagnoses", b), 400, "effects[0]");

  json c = tiny_diagnosis();
  c["job"]["experiments"]["settle"] = {{"config_file", "settle.json"}};
  require_error(s.post("/v1/diagnoses", c), 400, "job.experiments.settle.config_file");

  json e = tiny_diagnosis();
  e["incumbent"]["sliding_friction"] = 2.0;  // outside the parameter's bounds [0.1, 0.9]
  require_error(s.post("/v1/diagnoses", e), 400, "incumbent.sliding_friction");

  json f = tiny_diagnosis();
  f["seeds"] = 2;
  require_error(s.post("/v1/diagnoses", f), 400, "seeds");

  require_error(s.get("/v1/diagnoses/999"), 404, "id");
  require_error(s.get("/v1/diagnoses/abc"), 400, "id");
  // Nothing was queued by the refused submissions.
  CHECK(s.get_json("/v1/health")["jobs_queued"] == 0);
}

TEST_CASE("a transfer diagnosis takes its source from a succeeded diagnosis", "[service][diagnosis]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  auto r = s.post("/v1/diagnoses", tiny_diagnosis(0.5));
  REQUIRE(r);
  REQUIRE(r->status == 202);
  const long source = json::parse(r->body)["id"].get<long>();
  json src = s.wait_for("/v1/diagnoses/" + std::to_string(source), {"succeeded", "failed"}, 300.0);
  REQUIRE(src["state"] == "succeeded");

  json spec = tiny_diagnosis(0.6);
  spec["transfers"] = json::array({{{"name", "packing from the 0.5 fit"}, {"parameters", {"sliding_friction"}}, {"predict", {"packing"}}}});
  // Refused: no such source, a source that is not a diagnosis, a spec without transfers.
  require_error(s.post("/v1/diagnoses?transfer_from=999", spec), 404, "transfer_from");
  require_error(s.post("/v1/diagnoses?transfer_from=abc", spec), 400, "transfer_from");
  require_error(s.post("/v1/diagnoses?transfer_from=" + std::to_string(source), tiny_diagnosis(0.6)), 400, "transfer_from");
  CHECK(s.get_json("/v1/health")["jobs_queued"] == 0);

  auto t = s.post("/v1/diagnoses?transfer_from=" + std::to_string(source), spec);
  REQUIRE(t);
  INFO(t->body);
  REQUIRE(t->status == 202);
  json d = s.wait_for(json::parse(t->body)["url"].get<std::string>(), {"succeeded", "failed"}, 300.0);
  INFO(d.dump());
  REQUIRE(d["state"] == "succeeded");
  CHECK(d["transfer_from"] == source);
  REQUIRE(d["result"]["holdouts"].size() == 1);
  const json& h = d["result"]["holdouts"][0];
  CHECK(h["kind"] == "transfer");
  CHECK(h["stopped"].is_null());
  CHECK(h["transferred"][0]["name"] == "sliding_friction");
  CHECK(h["transferred"][0]["value"].get<double>() == Approx(0.5));
  // The source accepted no effect: its base and final models are the same prediction.
  CHECK(h["chi2_base"].get<double>() >= 0.0);
  CHECK(h["chi2_effect"] == h["chi2_base"]);
  // The prediction at the source's 0.5 reuses the source's own 5 seed runs from the cache.
  CHECK(d["result"]["cached"].get<int>() >= 5);
}
