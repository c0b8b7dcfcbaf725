// Job files as users have them: config_file references inlined by the client (as calibrate
// resolves them), and {"config_ref": NAME} naming the shipped experiment library on the server.
#include <filesystem>

#include "service/common/calibration_output.hpp"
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

