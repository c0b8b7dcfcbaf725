// Job files as users have them: config_file references inlined by the client (as calibrate
// resolves them), and {"config_ref": NAME} naming the shipped experiment library on the server.
#include <filesystem>

#include "service/common/calibration_output.hpp"
#include "service/http/experiment_library.hpp"
#include "engine/io/svg_plot.hpp"
#include "service/http/jobs.hpp"
#include "service_test_support.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {

const std::string kRoot = REGOCAL_SOURCE_DIR;

bool has_key_anywhere(const json& j, const std::string& key) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (it.key() == key || has_key_anywhere(it.value(), key)) return true;
    }
  } else if (j.is_array()) {
    for (const auto& v : j) {
      if (has_key_anywhere(v, key)) return true;
    }
  }
  return false;
}

}  // namespace

TEST_CASE("a shipped job file is inlined as calibrate resolves it and passes the server's checks", "[service][client]") {
  for (const std::string name : {"lhs1_quick", "lms1_quick", "box_settle_packing"}) {
    INFO(name);
    const std::string path = kRoot + "/configs/jobs/" + name + ".json";
    json inlined = inline_job_file(path);
    CHECK_FALSE(has_key_anywhere(inlined["experiments"], "config_file"));
    // The configs are the ones calibrate runs: the same resolver (load_job_spec).
    JobSpec local = load_job_spec(path);
    for (const auto& [id, config] : local.experiments) CHECK(inlined["experiments"][id] == config);
    CHECK_NOTHROW(http::validate_calibration_spec(inlined, http::RequestLimits{}));
  }
  // A reference that does not resolve fails here, naming the field, before anything is sent.
  ScratchDir dir;
  write_text_file(dir.file("job.json"), json{{"name", "x"}, {"simulant", "y"}, {"experiments", {{"a", {{"config_file", "missing.json"}}}}}}.dump());
  try {
    inline_job_file(dir.file("job.json"));
    FAIL("a missing config_file was inlined");
  } catch (const ConfigError& e) {
    CHECK(e.field() == "experiments.a.config_file");
  }
}

TEST_CASE("config_ref names a shipped experiment config, never a path", "[service][client]") {
  // Every file of configs/experiments is in the library, by its name.
  std::vector<std::string> files;
  for (const auto& f : std::filesystem::directory_iterator(kRoot + "/configs/experiments")) files.push_back(f.path().stem().string());
  std::sort(files.begin(), files.end());
  CHECK(http::shipped_experiment_names() == files);

  // lhs1_quick with references instead of files: the same job as the client's inlined one.
  json job = load_json_file(kRoot + "/configs/jobs/lhs1_quick.json");
  job["experiments"]["repose"] = {{"config_ref", "repose_quick"}};
  job["experiments"]["pin"] = {{"config_ref", "pin_on_disc_quick"}};
  CHECK(http::resolve_config_refs(job) == inline_job_file(kRoot + "/configs/jobs/lhs1_quick.json"));

  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  json version = s.get_json("/v1/version");
  CHECK(version["config_refs"] == files);
  json j = tiny_job(3);
  for (const json& bad : {json("no_such_config"), json("../experiments/repose_quick"), json("/etc/passwd"), json(3)}) {
    INFO(bad.dump());
    j["experiments"]["settle"] = {{"config_ref", bad}};
    require_error(s.post("/v1/jobs", j), 400, "experiments.settle.config_ref");
  }
  j["experiments"]["settle"] = {{"config_ref", "nope"}};
  auto r = s.post("/v1/jobs", j);
  REQUIRE(r);
  CHECK(r->body.find("repose_quick") != std::string::npos);  // the known names are listed
  j["experiments"]["settle"] = {{"config_ref", "box_settle"}, {"seed", 2}};
  require_error(s.post("/v1/jobs", j), 400, "experiments.settle.config_ref");
  // In a diagnosis, the field is anchored at its job.
  json d = {{"job", j}};
  d["job"]["experiments"]["settle"] = {{"config_ref", "nope"}};
  require_error(s.post("/v1/diagnoses", d), 400, "job.experiments.settle.config_ref");
  CHECK(s.get_json("/v1/jobs")["jobs"].empty());
}
