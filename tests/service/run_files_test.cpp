// The engine files of the runs the server simulates (service/http/run_files.hpp): kept under
// <db>.files/<run key>/ once the run is stored, listed and served by GET /v1/simulations/{key}/files
// and .../files/{path}, never a half directory for a cancelled run, and no path out of a run's
// directory.
#include <filesystem>
#include <fstream>
#include <set>

#include "db/database.hpp"
#include "db/owner.hpp"
#include "db/run_store.hpp"
#include "engine/experiments/experiment.hpp"
#include "service_test_support.hpp"

using namespace regocal;
using namespace regocal::test;
namespace fs = std::filesystem;

namespace {

// Entries of a directory by name (none when it does not exist).
std::set<std::string> entries(const fs::path& dir) {
  std::set<std::string> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
  return out;
}

std::set<std::string> listed_names(const json& listing) {
  std::set<std::string> out;
  for (const auto& f : listing["files"]) out.insert(f["name"].get<std::string>());
  return out;
}

// Runs one simulation to its end and returns its key.
std::string simulate(TestServer& s, const json& config) {
  auto r = s.post("/v1/simulations", config);
  REQUIRE(r);
  INFO(r->body);
  REQUIRE(r->status == 202);
  json done = s.wait_for(json::parse(r->body)["url"], {"succeeded", "failed", "cancelled"});
  INFO(done.dump());
  REQUIRE(done["state"] == "succeeded");
  return done["key"];
}

// A stored run, straight into the store (its result a placeholder, marked as such), for the routes'
// refusals: they need a key and a directory, not a simulation.
std::string seed_run(const std::string& db_path, double sliding_friction) {
  Database db(db_path);
  const json canonical = canonical_form(tiny_settle_config(sliding_friction));
  RunStore(db).insert(canonical, {{"fixture", "run_files_test placeholder"}}, 0.0);
  return run_key(canonical);
}

}  // namespace

TEST_CASE("a simulated run keeps its VTK and CSV files, listed and served, and a cached resubmission finds them", "[service][files]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  TestServer s(db);
  const json config = tiny_settle_config(0.3);
  const std::string key = simulate(s, config);
  CHECK(key == run_key(canonical_form(config)));  // the output directory is not part of the key

  // box_settle writes particles (VTK, CSV) and walls (VTK) when output.vtk and output.csv are on (the default).
  const fs::path root = db + ".files";
  CHECK(entries(root) == std::set<std::string>{key});  // no partial directory left
  json listing = s.get_json("/v1/simulations/" + key + "/files");
  CHECK(listing["key"] == key);
  CHECK(listing["note"].is_null());
  CHECK(listed_names(listing) == std::set<std::string>{"particles.csv", "particles.vtk", "walls.vtk"});
  std::uintmax_t total = 0;
  for (const auto& f : listing["files"]) {
    const std::string name = f["name"];
    CHECK(f["size_bytes"].get<std::uintmax_t>() == fs::file_size(root / key / name));
    CHECK(f["url"] == "/v1/simulations/" + key + "/files/" + name);
    total += f["size_bytes"].get<std::uintmax_t>();
  }
  CHECK(listing["total_bytes"] == total);

  auto vtk = s.get("/v1/simulations/" + key + "/files/particles.vtk");
  REQUIRE(vtk);
  REQUIRE(vtk->status == 200);
  CHECK(vtk->body.rfind("# vtk DataFile Version", 0) == 0);
  CHECK(vtk->body.find("POINTS 60 double") != std::string::npos);
  CHECK(vtk->get_header_value("Content-Type") == "application/octet-stream");
  CHECK(vtk->get_header_value("Content-Disposition") == "attachment; filename=\"" + key.substr(0, 12) + "-particles.vtk\"");
  CHECK(vtk->get_header_value("X-Content-Type-Options") == "nosniff");
  auto csv = s.get("/v1/simulations/" + key + "/files/particles.csv");
  REQUIRE(csv);
  REQUIRE(csv->status == 200);
  CHECK(csv->get_header_value("Content-Type") == "text/csv; charset=utf-8");
  CHECK(csv->body.rfind("id,x_m,y_m,z_m,radius_m", 0) == 0);
  CHECK(csv->body.size() == fs::file_size(root / key / "particles.csv"));
  // Read-only: no token needed; a key prefix works as for GET /v1/runs/{key}.
  CHECK(s.client->Get(("/v1/simulations/" + key.substr(0, 10) + "/files").c_str())->status == 200);
  CHECK(s.get_json("/v1/simulations/" + key.substr(0, 10) + "/files")["key"] == key);

  // The same config again is served from the cache, and its files are still there.
  auto again = s.post("/v1/simulations", config);
  REQUIRE(again);
  CHECK(again->status == 200);
  CHECK(json::parse(again->body)["cached"] == true);
  CHECK(listed_names(s.get_json("/v1/simulations/" + key + "/files")) == listed_names(listing));
  CHECK(s.get("/v1/simulations/" + key + "/files/walls.vtk")->body.rfind("# vtk DataFile Version", 0) == 0);
}

TEST_CASE("run file paths that try to leave the run's directory are 400, unknown keys and files 404", "[service][files]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  const std::string key = seed_run(db, 0.4);
  const std::string bare = seed_run(db, 0.6);  // stored without files
  const fs::path run_dir = fs::path(db + ".files") / key;
  fs::create_directories(run_dir / "seed1");
  std::ofstream(run_dir / "particles.vtk") << "# vtk DataFile Version 3.0\n";
  std::ofstream(run_dir / "seed1" / "walls.vtk") << "# vtk DataFile Version 3.0\nwalls\n";
  TestServer s(db);
  const std::string files = "/v1/simulations/" + key + "/files/";

  CHECK(listed_names(s.get_json("/v1/simulations/" + key + "/files")) == std::set<std::string>{"particles.vtk", "seed1/walls.vtk"});
  auto nested = s.get(files + "seed1/walls.vtk");
  REQUIRE(nested);
  CHECK(nested->status == 200);
  CHECK(nested->body == "# vtk DataFile Version 3.0\nwalls\n");

  // Out of the run's directory (to the database beside the files root, to /etc/passwd): refused
  // before any file is looked at, whether or not the target exists.
  for (const std::string& path : std::vector<std::string>{"../../store.db", "..", "../" + bare, "seed1/../particles.vtk", "./particles.vtk",
                                  "%2e%2e/%2e%2e/store.db", "..%2F..%2Fstore.db", "%2Fetc%2Fpasswd", "seed1//walls.vtk",
                                  "..%5C..%5Cstore.db", "particles.vtk%00.csv", "seed1/"}) {
    INFO(path);
    require_error(s.get(files + path), 400, "path");
  }
  // Unknown files and keys; malformed and ambiguous keys.
  require_error(s.get(files + "nope.vtk"), 404, "path");
  require_error(s.get(files + "seed1"), 404, "path");  // a directory is not a file
  const std::string unknown(64, 'e');
  require_error(s.get("/v1/simulations/" + unknown + "/files"), 404, "key");
  require_error(s.get("/v1/simulations/" + unknown + "/files/particles.vtk"), 404, "key");
  require_error(s.get("/v1/simulations/not-a-key/files"), 400, "key");
  require_error(s.get("/v1/simulations/ABCDEF12/files"), 400, "key");
  require_error(s.get("/v1/simulations/" + key + "/files?x=1"), 400, "x");

  // A run stored without files lists none and says why.
  json none = s.get_json("/v1/simulations/" + bare + "/files");
  CHECK(none["files"].empty());
  CHECK(none["total_bytes"] == 0);
  CHECK(none["note"].get<std::string>().find("no files were kept for this run") != std::string::npos);
  require_error(s.get("/v1/simulations/" + bare + "/files/particles.vtk"), 404, "path");
}

TEST_CASE("a server without run files lists none and says why; a new server removes a dead writer's partial directory", "[service][files]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  const std::string key = seed_run(db, 0.4);
  const fs::path root = db + ".files";
  // A partial directory of a writer that is gone (this pid with another start time: a reused pid)
  // and one of this live process.
  const detail::ProcessIdentity me = detail::this_process();
  const std::string dead = ".partial-" + std::to_string(me.pid) + ".1-" + key;
  const std::string live = ".partial-" + std::to_string(me.pid) + "." + me.start + "-" + key;
  fs::create_directories(root / dead);
  fs::create_directories(root / live);
  std::ofstream(root / dead / "particles.vtk") << "# vtk DataFile Version 3.0\n";
  {
    TestServer s(db, "test-token", 1 << 20, [](http::ServerOptions& o) { o.keep_run_files = false; });
    json none = s.get_json("/v1/simulations/" + key + "/files");
    CHECK(none["files"].empty());
    CHECK(none["note"].get<std::string>().find("--no-run-files") != std::string::npos);
    require_error(s.get("/v1/simulations/" + key + "/files/particles.vtk"), 404, "path");
    require_error(s.get("/v1/simulations/" + key + "/files/../store.db"), 400, "path");
    CHECK(entries(root) == std::set<std::string>{dead, live});  // files off: the root is not touched
  }
  TestServer s(db);
  CHECK(entries(root) == std::set<std::string>{live});
  CHECK(s.get_json("/v1/simulations/" + key + "/files")["files"].empty());  // partial files are never listed
}

TEST_CASE("a cancelled run leaves no directory; every run of a calibration and every replicate seed keeps its files", "[service][files]") {
  ScratchDir dir;
  const std::string db = dir.file("store.db");
  const fs::path root = db + ".files";
  TestServer s(db);

  // Cancelled in the middle of its run: nothing is stored, so nothing is kept, not even a partial directory.
  const std::string url = start_long_simulation(s);
  CHECK(entries(root).size() == 1);  // the run's partial directory
  CHECK((*entries(root).begin()).rfind(".partial-", 0) == 0);
  REQUIRE(s.del(url)->status == 202);
  CHECK(s.wait_for(url, {"cancelled", "failed", "succeeded"})["state"] == "cancelled");
  CHECK(entries(root).empty());

  // A calibration's batches: every run it simulated keeps its files.
  auto job = s.post("/v1/jobs", tiny_job(3));
  REQUIRE(job);
  REQUIRE(job->status == 202);
  json done = s.wait_for(json::parse(job->body)["url"], {"succeeded", "failed", "cancelled"});
  REQUIRE(done["state"] == "succeeded");
  json runs = s.get_json("/v1/runs");
  REQUIRE(runs["runs"].size() == done["result"]["evaluations_simulated"].get<std::size_t>());
  std::set<std::string> keys;
  for (const auto& run : runs["runs"]) {
    keys.insert(run["key"].get<std::string>());
    INFO(run.dump());
    CHECK(listed_names(s.get_json("/v1/simulations/" + run["key"].get<std::string>() + "/files")).count("particles.vtk") == 1);
  }
  CHECK(entries(root) == keys);

  // Replicates: each seed is a run of its own, with its own directory; the set's key is not a run.
  json rep = tiny_settle_config(0.2);
  rep["replicates"] = {{"count", 2}};
  auto rr = s.post("/v1/simulations", rep);
  REQUIRE(rr);
  REQUIRE(rr->status == 202);
  json rdone = s.wait_for(json::parse(rr->body)["url"], {"succeeded", "failed", "cancelled"});
  REQUIRE(rdone["state"] == "succeeded");
  const json seeds = rdone["result"]["replicates"]["keys"];
  REQUIRE(seeds.size() == 2);
  for (const auto& k : seeds) {
    CHECK(listed_names(s.get_json("/v1/simulations/" + k.get<std::string>() + "/files")) ==
          std::set<std::string>{"particles.csv", "particles.vtk", "walls.vtk"});
  }
  require_error(s.get("/v1/simulations/" + rdone["key"].get<std::string>() + "/files"), 404, "key");
}
