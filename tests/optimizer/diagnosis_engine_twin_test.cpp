#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <string>

#include "optimizer/diagnosis/engine_twin.hpp"
#include "tests/support/memo_evaluator.hpp"

using namespace regocal;
using regocal::test::MemoEvaluator;

// Engine twins (optimizer/diagnosis/engine_twin.hpp): data made by the DEM with a hidden effect.
// The tests run the shipped design (configs/jobs/engine_twin_design.json) with 3 data seeds instead
// of 5, so a data set costs 6 runs of ~3 s (the diagnosis keeps its 5 seeds, the gap map's minimum).
namespace {

const std::string kDesign = std::string(REGOCAL_SOURCE_DIR) + "/configs/jobs/engine_twin_design.json";

json design_json() {
  std::ifstream in(kDesign);
  return json::parse(in);
}

std::string base_dir() { return std::string(REGOCAL_SOURCE_DIR) + "/configs/jobs"; }

// The shipped design at 3 data seeds.
EngineTwinDesign small_design() {
  json j = design_json();
  j["twin"]["data_seeds"] = 3;
  return parse_engine_twin_design(j, base_dir());
}

size_t target_index(const DiagnosisSpec& spec, const std::string& name) {
  for (size_t i = 0; i < spec.job.targets.size(); ++i) if (spec.job.targets[i].name == name) return i;
  FAIL("no target " << name);
  return 0;
}

}  // namespace

TEST_CASE("an engine-twin design is read and checked, naming the field", "[diagnosis][twin_engine]") {
  const EngineTwinDesign d = load_engine_twin_design(kDesign);
  CHECK(d.truth.at("mu_s") == 0.45);
  CHECK(d.data_seeds == 5);
  CHECK(d.hidden == std::vector<std::string>{"rolling_resistance", "cohesion", "polydispersity", "embedding"});
  CHECK(d.missing == "rolling_resistance");
  CHECK(d.magnitudes == std::vector<double>{2, 4});
  CHECK_FALSE(d.spec.contains("twin"));

  json j = design_json();
  j["twin"]["hidden"][1] = "fairy_dust";
  CHECK_THROWS_WITH(parse_engine_twin_design(j, base_dir()), Catch::Contains("twin.hidden[1]") && Catch::Contains("fairy_dust"));
  j = design_json();
  j["twin"]["data_first_seed"] = 3;  // the diagnosis's own seeds are 1-5
  CHECK_THROWS_WITH(parse_engine_twin_design(j, base_dir()), Catch::Contains("twin.data_first_seed"));
  j = design_json();
  j["twin"]["truth"]["mu_s"] = 2.0;  // outside the parameter's bounds [0.1, 0.9]
  CHECK_THROWS_WITH(parse_engine_twin_design(j, base_dir()), Catch::Contains("incumbent.mu_s"));
  j = design_json();
  j["twin"]["magnitudes_sigma"] = json::array({-1});
  CHECK_THROWS_WITH(parse_engine_twin_design(j, base_dir()), Catch::Contains("twin.magnitudes_sigma"));
  j = design_json();
  j.erase("twin");
  CHECK_THROWS_WITH(parse_engine_twin_design(j, base_dir()), Catch::Contains("twin"));
  // polish_incumbent needs an incumbent.
  j = design_json();
  j.erase("twin");
  CHECK_THROWS_WITH(parse_diagnosis_spec(j, base_dir()), Catch::Contains("polish_incumbent"));
}

TEST_CASE("an engine effect's size search brackets m, where the secant through the null oscillates", "[diagnosis][twin_engine]") {
  EffectParameter width{"relative_width", "1", 0.0, 0.0, 0.6, false, false};
  std::vector<double> asked;
  // Polydispersity's w^3-like response, 4.2 sigma at the top of its prior: the secant through the
  // null goes 0.6 -> 0.286 (0.45 sigma) -> 1.26, i.e. back to the top, for ever (measured on the
  // engine twin, session 21). Regula falsi on the bracket ends it at the root 0.469 within 15 %.
  auto cubic = [&](double w) { asked.push_back(w); return 4.2 * std::pow(w / 0.6, 3); };
  const double w = search_effect_amplitude(width, 2.0, cubic);
  CHECK(std::abs(cubic(w) - 2.0) <= 0.15 * 2.0);
  CHECK(w == Approx(0.6 * std::cbrt(2.0 / 4.2)).margin(0.03));
  CHECK(asked.size() <= 8u);  // top + at most 6 steps (+ the check above)
  for (double a : asked) CHECK((a > 0.0 && a <= 0.6));

  // A linear response: one secant step lands on it (the search as before where it worked).
  asked.clear();
  auto linear = [&](double x) { asked.push_back(x); return 10.0 * x; };
  CHECK(search_effect_amplitude(width, 2.0, linear) == Approx(0.2).epsilon(1e-12));
  CHECK(asked.size() == 2u);

  // Seed noise that reverses the response (rolling resistance's 0.194 <-> 0.153 of session 21):
  // the closest amplitude seen is returned, within the bracket.
  asked.clear();
  auto noisy = [&](double x) {
    asked.push_back(x);
    return 12.0 * x + (static_cast<int>(asked.size()) % 2 == 0 ? 0.9 : -0.9);
  };
  const double rr = search_effect_amplitude(width, 2.0, noisy);
  CHECK(std::abs(12.0 * rr - 2.0) <= 0.9 + 0.15 * 2.0);
  CHECK(asked.size() <= 7u);

  // The prior ends first: its top, after one probe.
  asked.clear();
  CHECK(search_effect_amplitude(width, 9.0, cubic) == 0.6);
  CHECK(asked.size() == 1u);

  // A concave response (cohesion's on its 1e-7..0.1 J/m^2 prior: 8 sigma at the top, ~20x its
  // slope near the null): the Illinois rule keeps the interpolation from creeping down from the top.
  EffectParameter gamma{"surface_energy_J_m2", "J/m^2", 1e-7, 1e-7, 0.1, true, false};
  auto steep = [&](double g) { return 8.0 * std::pow(g / 0.1, 0.25); };
  const double g = search_effect_amplitude(gamma, 2.0, steep);
  CHECK(std::abs(steep(g) - 2.0) <= 0.15 * 2.0);
}

TEST_CASE("engine-twin data are the DEM's runs with the hidden effect on, sized in the twin's sigma", "[diagnosis][twin_engine]") {
  static const EngineTwinDesign design = small_design();
  // Shared by the sections (Catch runs the test once per section): each run is simulated once.
  static MemoEvaluator ev;
  const int before = ev.simulated;
  EngineTwinGenerator gen(design, ev, 1, 2);
  const DiagnosisSpec& spec = gen.spec();
  const size_t n = spec.job.targets.size();
  CHECK(gen.simulated() == ev.simulated - before);
  CHECK(ev.simulated >= 6);  // the null data: 3 heaps, 3 pin slices (on the first entry)

  // The twin's sigma: the lab's and the data seeds' scatter of the mean in quadrature.
  const EngineTwinData null = gen.data("none", 0.0, 0);
  for (size_t i = 0; i < n; ++i) {
    INFO(spec.job.targets[i].name);
    const double lab = spec.job.targets[i].sigma;
    CHECK(gen.sigma()[i] == Approx(std::sqrt(lab * lab + null.sd[i] * null.sd[i] / 3.0)).epsilon(1e-12));
    CHECK(gen.sigma()[i] >= lab);
  }
  // The heap's h/r scatters by degrees between seeds of this small heap: the data seeds' part dominates.
  const size_t hr = target_index(spec, "repose h/r");
  CHECK(null.sd[hr] > 0.3);

  SECTION("embedding: an exact term on the same runs, of the requested size") {
    const int runs = ev.simulated, requests = ev.requests;
    const EngineTwinData d = gen.data("embedding", 4.0, 0);
    CHECK(ev.simulated == runs);  // no new run
    CHECK(ev.requests == requests);  // not even a cache lookup: the null runs' stored results
    CHECK(d.achieved == Approx(4.0).epsilon(1e-6));
    REQUIRE(d.moved.size() == 4);  // the four mass targets
    CHECK(d.amplitude > 0.0);
    CHECK(d.amplitude <= 0.05);
    for (size_t i = 0; i < n; ++i) {
      const auto& t = spec.targets[i];
      const bool mass = spec.job.targets[i].field.rfind("predicted_mass_change_g", 0) == 0;
      const double expected = mass ? d.amplitude * (1.0 - std::exp(-t.covariates.at("sliding_distance_m") / 10.0)) : 0.0;
      INFO(spec.job.targets[i].name);
      CHECK(d.mean[i] - null.mean[i] == Approx(expected).margin(1e-15));
    }
  }

  SECTION("rolling resistance: new heaps at the amplitude, the pin slices untouched") {
    const int runs = ev.simulated;
    const EngineTwinData d = gen.data("rolling_resistance", 4.0, 0);
    // The size search: the top of the range, then up to 6 steps, 3 heaps each; the data of
    // realisation 0 are the heaps of its closest step (served again).
    const int new_runs = ev.simulated - runs;
    CHECK(new_runs % 3 == 0);
    CHECK(new_runs >= 3);
    CHECK(new_runs <= 21);
    CHECK(d.amplitude > 0.0);
    CHECK(d.amplitude <= 0.5);
    // Reached within 15 % of the request, unless the prior ended first or the search ran out.
    CHECK((d.amplitude == 0.5 || std::abs(d.achieved - 4.0) <= 0.15 * 4.0 || new_runs == 21));
    REQUIRE(d.moved.size() == 3);  // h/r, apex, packing
    for (size_t i = 0; i < n; ++i) {
      INFO(spec.job.targets[i].name);
      if (spec.job.targets[i].experiment == "pin") CHECK(d.mean[i] == null.mean[i]);
    }
    CHECK(d.mean[hr] != null.mean[hr]);
    CHECK(d.achieved >= 0.0);
    CHECK(d.peak > 0.0);
  }

  SECTION("observe_model: another observation effect on stored runs, as predict_model would observe it") {
    DiagnosisSpec s = spec;
    s.seeds = 3;
    s.first_seed = design.data_first_seed;
    std::vector<double> theta;
    for (const auto& p : s.job.parameters) theta.push_back(design.truth.at(p.name));
    const ModelPrediction runs = predict_model(s, ev, theta, {});
    REQUIRE(runs.results.at("repose").size() == 3);
    REQUIRE(runs.results.at("pin").size() == 3);
    const std::map<std::string, std::vector<double>> on{{"embedding", {0.004, 10.0}}};
    const int requests = ev.requests;
    const ModelPrediction read = observe_model(s, runs, on);
    CHECK(ev.requests == requests);
    const ModelPrediction direct = predict_model(s, ev, theta, on);
    REQUIRE(read.mean.size() == direct.mean.size());
    for (size_t i = 0; i < read.mean.size(); ++i) {
      CHECK(read.mean[i] == direct.mean[i]);
      CHECK(read.sd[i] == direct.sd[i]);
    }
    CHECK(read.mean != runs.mean);  // the mass targets moved
    CHECK_THROWS_WITH(observe_model(s, runs, {{"rolling_resistance", {0.1}}}),
                      Catch::Contains("effects.rolling_resistance") && Catch::Contains("engine effect"));
    CHECK_THROWS_WITH(observe_model(s, runs, {{"embedding", {0.004}}}), Catch::Contains("effects.embedding"));
    ModelPrediction no_pin = runs;
    no_pin.results.erase("pin");
    CHECK_THROWS_WITH(observe_model(s, no_pin, on), Catch::Contains("runs") && Catch::Contains("pin"));
  }

  SECTION("the diagnosis spec: reading noise of the lab's sigma, the truth as the polished incumbent") {
    const json a = gen.diagnosis_spec(null, 7), b = gen.diagnosis_spec(null, 7), c = gen.diagnosis_spec(null, 8);
    CHECK(a == b);
    CHECK(a != c);
    for (size_t i = 0; i < n; ++i) {
      const double noise = a["job"]["targets"][i]["value"].get<double>() - null.mean[i];
      CHECK(std::abs(noise) <= 5.0 * spec.job.targets[i].sigma);
      CHECK(a["job"]["targets"][i]["sigma"].get<double>() == gen.sigma()[i]);
    }
    const DiagnosisSpec parsed = parse_diagnosis_spec(a, base_dir());
    CHECK(parsed.polish_incumbent);
    CHECK(parsed.incumbent.at("mu_pin") == 0.4);
    const DiagnosisSpec without = parse_diagnosis_spec(gen.diagnosis_spec(null, 7, "rolling_resistance"), base_dir());
    CHECK(without.effects.size() + 1 == spec.effects.size());
    for (const auto& e : without.effects) CHECK(e.name != "rolling_resistance");
  }
}

TEST_CASE("the reduced engine-twin matrix: a null twin unflagged, embedding at 4 sigma attributed, on DEM data", "[diagnosis][twin_engine][matrix]") {
  // CI's engine-twin matrix (issue #15, item 3): the shipped design at 3 data seeds, with a library
  // of rolling resistance, embedding and third-body lift, one polish step and one refit, one
  // realisation of a null twin and of an embedding twin at 4 sigma (~100 DEM runs: 7 min of one
  // core with 2 polish steps, measured 25 Dec; the second step bought no verdict). The full matrix
  // (`regocal diagnose-twin --engine`: four hidden effects at 2 and 4 sigma, 3 realisations, null
  // and missing-effect twins) is docs/diagnosis.md's "Engine-twin matrix".
  json j = design_json();
  j["twin"]["data_seeds"] = 3;
  j["polish_steps"] = 1;
  j["max_refits"] = 1;
  j["effects"] = json::array({json{{"name", "rolling_resistance"}, {"experiments", {"repose"}}}, "embedding", "third_body_lift"});
  j["twin"]["hidden"] = json::array({"embedding"});
  const EngineTwinDesign design = parse_engine_twin_design(j, base_dir());
  MemoEvaluator ev;
  EngineTwinOptions o;
  o.replicates = 1;
  o.magnitudes = {4.0};
  o.missing_twins = false;
  o.threads = 2;
  const TwinReport r = run_engine_twin_matrix(design, ev, o);
  REQUIRE(r.cases.size() == 2);
  for (const auto& c : r.cases) {
    INFO(c.truth << " -> " << c.verdict << " (flagged " << c.gap_flagged << ", " << c.simulated << " runs)");
    CHECK(c.verdict == (c.truth == "none" ? "unattributed" : c.truth));
  }
  CHECK(r.cases[0].achieved == Approx(4.0).epsilon(1e-6));  // an observation effect's size is exact
  CHECK(r.false_flag_rate == 0.0);
  CHECK(r.wrong_attribution_rate == 0.0);
  REQUIRE(r.recall.size() == 1);
  CHECK(r.recall[0].second == 1.0);
  CHECK(r.data_simulated == 6);  // the null data; embedding is a term on the same runs
  CHECK(r.verdict_labels == std::vector<std::string>{"rolling_resistance", "embedding", "third_body_lift", "unattributed"});
  CHECK(r.cases[0].simulated > 0);
  CHECK(ev.simulated == r.data_simulated + r.cases[0].simulated + r.cases[1].simulated);
}
