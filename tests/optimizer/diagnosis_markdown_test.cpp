#include <catch2/catch.hpp>

#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/diagnosis_markdown.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/diagnosis/twin.hpp"

using namespace regocal;

// The Markdown report says, in words a person reads, what diagnosis.json says: on the 4-sigma
// embedding twin of diagnosis_twin_test.cpp, the flagged group, the accepted effect and the
// hold-out shrinkage all appear, with the numbers of the JSON.
TEST_CASE("the Markdown report of a diagnosis carries its gap map, ranked effects and hold-out", "[diagnosis][report]") {
  json js = twin_diagnosis_spec("embedding", 4.0, 11 + 7919 * 17);
  // Hold out the two earliest pin-mass targets (embedding acts there most): fit on the rest.
  json fit = json::array(), predict = json::array();
  for (const auto& t : js["job"]["targets"]) {
    const std::string name = t["name"];
    (name.find("mass") != std::string::npos && predict.size() < 2 ? predict : fit).push_back(name);
  }
  REQUIRE(predict.size() == 2);
  js["holdouts"] = json::array({{{"name", "early mass from the rest"}, {"fit", fit}, {"predict", predict}}});
  DiagnosisSpec spec = parse_diagnosis_spec(js, ".", JobSpecOptions{false});
  ReducedLabEvaluator ev;
  const json j = to_json(diagnose(spec, ev));
  const std::string md = diagnosis_markdown(j);
  INFO(md);
  CHECK(md.find("#### Where: the gap map") != std::string::npos);
  CHECK(md.find("**the model is rejected**") != std::string::npos);  // a 4-sigma effect is a misfit
  CHECK(md.find("**Selected effects**: `embedding`") != std::string::npos);
  for (const auto& t : j["gap_map"]["targets"]) CHECK(md.find("| " + t["name"].get<std::string>() + " |") != std::string::npos);
  // One row per effect of the library, in the JSON's ranking.
  size_t at = 0;
  for (const auto& e : j["effects"]) {
    const size_t pos = md.find("| " + e["name"].get<std::string>() + " | " + e["level"].get<std::string>() + " |", at);
    REQUIRE(pos != std::string::npos);
    at = pos;
  }
  REQUIRE_FALSE(j["holdouts"].empty());
  CHECK(md.find(j["holdouts"][0]["name"].get<std::string>()) != std::string::npos);
  CHECK(md.find("#### The gap map after adding the selected effects") != std::string::npos);
  // Each effect's signature: a row naming its parameter step and the targets it moves most.
  CHECK(md.find("What each effect moves") != std::string::npos);
  CHECK(md.find("| embedding | saturation_mass_g + ") != std::string::npos);
  // Where the DEM runs went: each stage with its simulated and requested runs.
  const auto& by_stage = j.at("runs_by_stage");
  REQUIRE_FALSE(by_stage.empty());
  CHECK(md.find("Simulated by stage: " + by_stage[0]["stage"].get<std::string>() + " " +
                std::to_string(by_stage[0]["simulated"].get<int>()) + " of " + std::to_string(by_stage[0]["requested"].get<int>())) !=
        std::string::npos);
  CHECK_THROWS(diagnosis_markdown(json::object()));  // a non-report is refused, not rendered empty
}
