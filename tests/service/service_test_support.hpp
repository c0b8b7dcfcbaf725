#pragma once
// Shared by the service tests: a temporary database, an in-process server on an ephemeral port,
// a real HTTP client, and a tiny box_settle config (60 particles, 0.05 s simulated) so that a
// calibration job of a few evaluations finishes in seconds.
#include <httplib.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "engine/config/config_reader.hpp"
#include "service/http/server.hpp"
#include "tests/support/scratch_dir.hpp"

namespace regocal::test {

// A 4xx/5xx answer with the JSON error body naming `field` (empty: no field), and no paths or
// traces of this machine in the message.
inline void require_error(const httplib::Result& r, int status, const std::string& field) {
  REQUIRE(r);
  INFO(r->body);
  CHECK(r->status == status);
  json e = json::parse(r->body);
  REQUIRE(e.contains("error"));
  CHECK(e["error"]["status"] == status);
  if (field.empty()) CHECK(e["error"]["field"].is_null());
  else CHECK(e["error"]["field"] == field);
  // No paths of this machine, no traces.
  CHECK(e["error"]["message"].get<std::string>().find(REGOCAL_SOURCE_DIR) == std::string::npos);
  CHECK(e["error"]["message"].get<std::string>().find("/tmp") == std::string::npos);
}

inline json tiny_settle_config(double sliding_friction = 0.5) {
  return {{"experiment", "box_settle"},
          {"seed", 1},
          {"materials",
           {{"regolith", {{"density_kg_m3", 2500}, {"youngs_modulus_Pa", 1e7}, {"poisson_ratio", 0.25}}},
            {"steel", {{"density_kg_m3", 7950}, {"youngs_modulus_Pa", 2e11}, {"poisson_ratio", 0.3}}}}},
          {"pairs",
           {{"regolith-regolith", {{"restitution", 0.5}, {"sliding_friction", sliding_friction}, {"rolling_friction", 0.1}}},
            {"regolith-steel", {{"restitution", 0.5}, {"sliding_friction", 0.5}, {"rolling_friction", 0.1}}}}},
          {"particles",
           {{"material", "regolith"},
            {"count", 60},
            {"size_distribution", {{"kind", "uniform"}, {"min_radius_m", 0.0008}, {"max_radius_m", 0.001}}}}},
          {"box", {{"size_m", {0.01, 0.01, 0.02}}, {"wall_material", "steel"}, {"fill_height_m", 0.02}}},
          {"settle", {{"max_time_s", 0.05}, {"kinetic_energy_per_particle_J", 1e-10}}},
          {"output", {{"interval_s", 0.025}}}};
}

// One searched parameter (regolith-regolith sliding friction) against the packing fraction.
// A target of 0.9 (above the densest sphere packing, 0.74) is never reached: such a job runs its
// whole budget (or until it stalls) instead of converging early, for cancel and restart tests.
inline json tiny_job(int budget, const std::string& simulant = "test-simulant", double max_time_s = 0.05,
                     double target_packing = 0.5) {
  json config = tiny_settle_config();
  config["settle"]["max_time_s"] = max_time_s;
  // 60 particles come to rest in a few hundredths of a second; a threshold this low makes every
  // evaluation simulate the whole max_time_s, so its length is known.
  config["settle"]["kinetic_energy_per_particle_J"] = 1e-30;
  return {{"name", "tiny settle"},
          {"simulant", simulant},
          {"experiments", {{"settle", config}}},
          {"parameters",
           {{{"name", "sliding_friction"},
             {"unit", "1"},
             {"bounds", {0.1, 0.9}},
             {"keys", {{{"experiment", "settle"}, {"key", "pairs.regolith-regolith.sliding_friction"}}}}}}},
          {"targets",
           {{{"name", "packing"}, {"experiment", "settle"}, {"field", "packing_fraction"}, {"value", target_packing}, {"sigma", 0.02}, {"unit", "1"}}}},
          {"budget", budget},
          {"seed", 1}};
}

struct TestServer {
  std::unique_ptr<http::Server> server;
  std::unique_ptr<httplib::Client> client;
  std::string token;

  // `adjust` changes the options before the server is made (e.g. keep_run_files = false).
  explicit TestServer(const std::string& db_path, std::string token_ = "test-token", std::size_t max_body = 1 << 20,
                      const std::function<void(http::ServerOptions&)>& adjust = {})
      : token(std::move(token_)) {
    http::ServerOptions o;
    o.db_path = db_path;
    o.port = 0;
    o.workers = 1;
    o.threads_per_job = 1;
    o.http_threads = 4;
    o.token = token;
    o.idle_poll_s = 0.05;
    o.limits.max_body_bytes = max_body;
    if (adjust) adjust(o);
    server = std::make_unique<http::Server>(o);
    server->start();
    client = std::make_unique<httplib::Client>("127.0.0.1", server->port());
    client->set_read_timeout(60, 0);
  }

  httplib::Headers auth() const { return {{"Authorization", "Bearer " + token}}; }

  httplib::Result get(const std::string& path, const httplib::Headers& h = {}) { return client->Get(path.c_str(), h); }
  httplib::Result post(const std::string& path, const json& body) { return client->Post(path.c_str(), auth(), body.dump(), "application/json"); }
  httplib::Result del(const std::string& path) { return client->Delete(path.c_str(), auth()); }

  json get_json(const std::string& path) {
    auto r = get(path);
    REQUIRE(r);
    INFO(path << " -> " << r->status << " " << r->body);
    REQUIRE(r->status == 200);
    return json::parse(r->body);
  }

  // Polls until the job reaches one of the states (or fails the test after `timeout_s`).
  json wait_for(const std::string& url, const std::vector<std::string>& states, double timeout_s = 120.0) {
    auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    json j;
    while (std::chrono::steady_clock::now() < deadline) {
      j = get_json(url);
      if (std::find(states.begin(), states.end(), j["state"].get<std::string>()) != states.end()) return j;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    FAIL("timed out waiting for " << url << "; last: " << j.dump());
    return j;
  }

  // Polls until `pred(job)` holds.
  template <class P>
  json wait_until(const std::string& url, P pred, double timeout_s = 120.0) {
    auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    json j;
    while (std::chrono::steady_clock::now() < deadline) {
      j = get_json(url);
      if (pred(j)) return j;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    FAIL("timed out waiting on " << url << "; last: " << j.dump());
    return j;
  }
};

// A simulation that runs for minutes once started (a settle held for 100 s of simulated time),
// posted and followed until it is running: the subject of the cancel tests. Returns its URL.
inline std::string start_long_simulation(TestServer& s) {
  json c = tiny_settle_config();
  c["settle"]["max_time_s"] = 100.0;  // minutes of wall time
  c["settle"]["kinetic_energy_per_particle_J"] = 1e-30;
  auto r = s.post("/v1/simulations", c);
  REQUIRE(r);
  REQUIRE(r->status == 202);
  const std::string url = json::parse(r->body)["url"];
  s.wait_until(url, [](const json& j) { return j["state"] == "running" && j["progress"].is_object(); });
  return url;
}

// Value of an unlabelled or labelled sample in Prometheus text ("name" or "name{a=\"b\"}").
inline double metric(const std::string& text, const std::string& sample) {
  auto pos = text.find("\n" + sample + " ");
  if (pos == std::string::npos) return -1.0;
  return std::stod(text.substr(pos + sample.size() + 2));
}

}  // namespace regocal::test
