// A synthetic simulant recovered through `regocal calibrate --simulant` as a user runs it: its
// heap readings are made by the engine at a known surface energy (five lifts at seeds the
// calibration never uses: the lab's scatter), the sheet gives only h/r, so the job searches the
// surface energy alone and holds friction (service/common/simulant_job.hpp), and the calibrated
// value must lie within 2 stderr of the truth with a stderr that says something.
//
// CI-sized through the sheet's own test conditions: a 14 mm x 21 mm cylinder lifted at 0.05 m/s
// (~800 grains of the quick fidelity's 1.6 mm, ~3 s of one core per heap), budget 8. Measured 20
// Dec, friction 0.5, seeds 1/2: h/r 5.2/5.0, 9.4/6.2, 10.8/8.0, 17.9/18.8 deg at surface energy
// 0.0045, 0.01, 0.02, 0.045 J/m^2: the read-out rises ~5.7 deg per e-fold of surface energy
// against ~2 deg of seed scatter.
#include <cmath>
#include <cstdlib>

#include "engine/evaluator/evaluator.hpp"
#include "engine/io/svg_plot.hpp"
#include "service/common/job_input.hpp"
#include "service/common/simulant_job.hpp"
#include "service_test_support.hpp"

using namespace regocal;
using regocal::test::ScratchDir;

namespace {

constexpr double kTrueSurfaceEnergy_J_m2 = 0.02;

json synthetic_sheet(const std::vector<double>& readings) {
  json m = {{"name", "repose h/r"}, {"test", "repose_cylinder_lift"}, {"operator", "h_over_r"}, {"unit", "deg"},
            {"replicates", readings}, {"source", "the engine at surface energy 0.02 J/m^2, friction 0.5, seeds 101-105"}};
  return {{"sheet_format", kSimulantSheetFormat},
          {"name", "SYNTH-1"},
          {"description", "synthetic simulant: its measurements made by the engine at known parameters"},
          {"dem_true_density_kg_m3", 2166.67},
          {"tests", {{"repose_cylinder_lift", {{"conditions", {{"cylinder_inner_diameter_m", 0.014}, {"cylinder_height_m", 0.021}, {"lift_speed_m_s", 0.05}}},
                                               {"source", "synthetic"}}}}},
          {"measurements", json::array({m})}};
}

// The synthetic lab: the heap the job will run, at the true surface energy, one lift per seed.
std::vector<double> lab_readings() {
  const json job = calibration_job_from_sheet(parse_simulant_sheet(synthetic_sheet({1.0, 2.0})), "quick");
  const JobSpec spec = parse_calibration_input({job, ".", "synthetic"});
  json config = experiment_config(spec, "repose", {kTrueSurfaceEnergy_J_m2});
  config.erase("replicates");
  EngineEvaluator engine;
  RunContext ctx;
  ctx.threads = 1;
  std::vector<double> out;
  for (int seed = 101; seed <= 105; ++seed) {
    config["seed"] = seed;
    out.push_back(engine.evaluate(config, ctx).result.at("angles_deg").at("h_over_r").get<double>());
  }
  return out;
}

int run(const std::string& args) { return std::system((std::string(REGOCAL_BINARY) + " " + args + " > /dev/null 2>&1").c_str()); }

}  // namespace

TEST_CASE("a synthetic simulant is recovered within 2 stderr through calibrate --simulant", "[service][simulant][engine]") {
  ScratchDir dir;
  const std::vector<double> readings = lab_readings();
  write_text_file(dir.file("synth.json"), synthetic_sheet(readings).dump(2));
  const std::string common = " --db " + dir.file("runs.db") + " --threads 1";
  REQUIRE(run("calibrate --simulant " + dir.file("synth.json") + " --fidelity quick --budget 8 --out " + dir.file("out") + common) == 0);

  const json result = load_json_file(dir.file("out/result.json"));
  const json& g = result.at("parameters").at("surface_energy_J_m2");
  const double value = g.at("value"), stderr_ = g.at("stderr");
  INFO("readings " << json(readings).dump() << "; surface energy " << value << " +- " << stderr_);
  CHECK(std::abs(value - kTrueSurfaceEnergy_J_m2) <= 2.0 * stderr_);
  CHECK(stderr_ < 0.6 * kTrueSurfaceEnergy_J_m2);  // determined, not a bound-to-bound band
  CHECK(result.at("parameters").size() == 1);
  REQUIRE(result.at("held_parameters").size() == 2);
  CHECK(result["held_parameters"][0]["name"] == "sliding_friction");
  CHECK(result["held_parameters"][0]["value"] == 0.5);
  CHECK(result["held_parameters"][1]["name"] == "rolling_friction");
  CHECK(result["held_parameters"][1]["value"] == 0.1);
  CHECK(result.at("built_from_sheet").at("sheet") == "SYNTH-1");

  // The job written beside the result reruns as it is, every run served from the cache.
  REQUIRE(run("calibrate " + dir.file("out/job.json") + " --out " + dir.file("rerun") + common) == 0);
  const json again = load_json_file(dir.file("rerun/result.json"));
  CHECK(again.at("evaluations_simulated") == 0);
  CHECK(again["parameters"]["surface_energy_J_m2"]["value"] == value);
}
