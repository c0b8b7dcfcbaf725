// POST /v1/simulants with a simulant sheet, and POST /v1/simulants/{name}/calibrations: the job
// built from the stored sheet, 201 / 400 / 404 / 409, and a resubmission answered with the job
// already there instead of a second one.
#include "service_test_support.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {

const std::string kRoot = REGOCAL_SOURCE_DIR;

}  // namespace

TEST_CASE("a stored simulant sheet becomes a calibration job over HTTP", "[service][simulant]") {
  ScratchDir dir;
  TestServer s(dir.file("service.db"));
  const json sheet = load_json_file(kRoot + "/configs/simulants/lms1.json");

  // 404 before the simulant exists.
  require_error(s.post("/v1/simulants/LMS-1/calibrations", json::object()), 404, "name");

  // A bad sheet: 400 naming the field inside the sheet, nothing stored.
  json bad = sheet;
  bad["measurements"][0]["operator"] = "photo_tangent";
  require_error(s.post("/v1/simulants", {{"sheet", bad}}), 400, "sheet.measurements[0].operator");
  require_error(s.get("/v1/simulants/LMS-1"), 404, "name");
  require_error(s.post("/v1/simulants", {{"sheet", sheet}, {"name", "LMS-1"}}), 400, "name");

  auto created = s.post("/v1/simulants", {{"sheet", sheet}});
  REQUIRE(created);
  INFO(created->body);
  REQUIRE(created->status == 201);
  const json stored = s.get_json("/v1/simulants/LMS-1");
  CHECK(stored["data"]["sheet"] == sheet);
  CHECK(stored["measurements"].size() == sheet["measurements"].size());
  CHECK(stored["measurements"][0]["observable"] == "repose_cylinder_lift.h_over_r");
  require_error(s.post("/v1/simulants", {{"sheet", sheet}}), 409, "name");

  // A simulant stored without a sheet cannot be calibrated from its record: 409.
  REQUIRE(s.post("/v1/simulants", {{"name", "MGS-1"}, {"data", {{"particle_density_kg_m3", 2700}}}})->status == 201);
  require_error(s.post("/v1/simulants/MGS-1/calibrations", json::object()), 409, "name");

  // Bad calibration requests: 400 naming the field.
  require_error(s.post("/v1/simulants/LMS-1/calibrations", {{"fidelity", "fast"}}), 400, "fidelity");
  require_error(s.post("/v1/simulants/LMS-1/calibrations", {{"budget", 0}}), 400, "budget");
  require_error(s.post("/v1/simulants/LMS-1/calibrations", {{"colour", "grey"}}), 400, "colour");

  auto first = s.post("/v1/simulants/LMS-1/calibrations", {{"fidelity", "quick"}});
  REQUIRE(first);
  INFO(first->body);
  REQUIRE(first->status == 201);
  const json a = json::parse(first->body);
  CHECK(a["existing"] == false);
  CHECK(a["job"]["targets"].size() == 3);
  CHECK(a["job"]["parameters"].size() == 3);
  CHECK(a["job"]["_built_from_sheet"]["sheet"] == "LMS-1");
  CHECK(first->get_header_value("Location") == a["url"].get<std::string>());
  // The job is stored with the shipped configs inlined, as POST /v1/jobs stores one.
  const json job = s.get_json(a["url"].get<std::string>());
  CHECK(job["spec"]["experiments"]["repose"]["experiment"] == "repose");
  CHECK(job["spec"]["simulant"] == "LMS-1");

  // The same request again is the same job, not a second one.
  auto second = s.post("/v1/simulants/LMS-1/calibrations", json::object());  // quick is the default
  REQUIRE(second);
  REQUIRE(second->status == 200);
  const json b = json::parse(second->body);
  CHECK(b["id"] == a["id"]);
  CHECK(b["existing"] == true);
  CHECK(s.get_json("/v1/jobs?simulant=LMS-1")["jobs"].size() == 1);

  // Once cancelled it is not reused: a new request makes a new job.
  REQUIRE(s.del(a["url"].get<std::string>())->status < 300);
  s.wait_for(a["url"].get<std::string>(), {"cancelled"});
  auto third = s.post("/v1/simulants/LMS-1/calibrations", json::object());
  REQUIRE(third->status == 201);
  CHECK(json::parse(third->body)["id"] != a["id"]);
  REQUIRE(s.del(json::parse(third->body)["url"].get<std::string>())->status < 300);
}
