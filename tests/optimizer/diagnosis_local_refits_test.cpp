#include <catch2/catch.hpp>

#include <cmath>
#include <set>

#include "optimizer/calibration.hpp"
#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/diagnosis_markdown.hpp"
#include "optimizer/diagnosis/diagnosis_run.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/diagnosis/twin.hpp"

using namespace regocal;

// The "local" refit method (DiagnosisSpec::refits, optimizer/diagnosis/diagnosis.hpp): every fit
// after the base calibration is a Gauss-Newton polish on the common-seed Jacobians the score tests
// already measured, each step confirmed by a prediction. Twins on the reduced lab model with the
// noise seeds of the quick matrix's cells (seed 11 + 7919 * cell), as tests/optimizer/diagnosis_twin_test.cpp.

namespace {

DiagnosisReport diagnose_with(json spec, const std::string& refits, Evaluator& ev) {
  spec["refits"] = refits;
  return diagnose(parse_diagnosis_spec(spec, ".", JobSpecOptions{false}), ev, {});
}

// Model runs after the base calibration (which both methods share, run for run).
int runs_after_base(const DiagnosisReport& r, const DiagnosisReport& base_only) {
  return (r.evaluations - r.cached) - (base_only.evaluations - base_only.cached);
}

// The same spec with nothing to refit: the base calibration, seeds, base polish and Jacobians only.
DiagnosisReport base_stages(json spec, const std::string& refits, Evaluator& ev) {
  spec["max_refits"] = 0;
  return diagnose_with(spec, refits, ev);
}

}  // namespace

TEST_CASE("refits is read and checked", "[diagnosis][local]") {
  json j = twin_diagnosis_spec("none", 0.0, 1);
  CHECK(parse_diagnosis_spec(j, ".", JobSpecOptions{false}).refits == "calibration");
  j["refits"] = "local";
  CHECK(parse_diagnosis_spec(j, ".", JobSpecOptions{false}).refits == "local");
  j["refits"] = "global";
  try {
    parse_diagnosis_spec(j, ".", JobSpecOptions{false});
    FAIL("refits 'global' accepted");
  } catch (const ConfigError& e) {
    CHECK(e.field() == "refits");
    CHECK(std::string(e.what()).find("local") != std::string::npos);
  }
}

TEST_CASE("local refits attribute an observation-level twin with a fraction of the calibration method's runs", "[diagnosis][local]") {
  // Embedding at 4 sigma (quick-matrix cell 17), attributed by both methods. The calibration
  // method runs a Bayesian loop per refit and per held-out refit; the local one a few confirmed
  // Gauss-Newton steps.
  json j = twin_diagnosis_spec("embedding", 4.0, 11 + 7919 * 17);
  json fit = json::array();
  for (const auto& t : j["job"]["targets"]) {
    if (t["name"] != "mass R2" && t["name"] != "mass R6") fit.push_back(t["name"]);
  }
  j["holdouts"] = json::array({{{"name", "early wear from late"}, {"fit", fit}, {"predict", {"mass R2", "mass R6"}}}});
  ReducedLabEvaluator ev_cal, ev_loc, ev_base_cal, ev_base_loc;
  const DiagnosisReport cal = diagnose_with(j, "calibration", ev_cal), loc = diagnose_with(j, "local", ev_loc);
  const int after_cal = runs_after_base(cal, base_stages(j, "calibration", ev_base_cal));
  const int after_loc = runs_after_base(loc, base_stages(j, "local", ev_base_loc));
  INFO("model runs after the base calibration: calibration " << after_cal << ", local " << after_loc);
  REQUIRE(cal.selected == std::vector<std::string>{"embedding"});
  REQUIRE(loc.selected == std::vector<std::string>{"embedding"});
  CHECK(after_loc * 2 < after_cal);
  // The held-out test is judged, and the early mass gain is explained out of sample.
  REQUIRE(loc.holdouts.size() == 1);
  CHECK(loc.holdouts[0].stopped.empty());
  CHECK(loc.holdouts[0].shrinkage > 0.5);
  // The effect's fitted parameters carry finite Gauss-Newton errors and are off their bounds.
  bool found = false;
  for (const auto& v : loc.effects) {
    if (v.name != "embedding") continue;
    found = true;
    REQUIRE_FALSE(v.fitted.empty());
    for (const auto& f : v.fitted) {
      INFO(f.name << " = " << f.value << " +- " << f.stderr_);
      CHECK(std::isfinite(f.stderr_));
      CHECK(f.stderr_ > 0);
      CHECK_FALSE(f.at_bound);
    }
  }
  CHECK(found);
  // The report says how it was fitted.
  const json out = to_json(loc);
  CHECK(out.at("refits") == "local");
  CHECK(out.at("jacobians").get<std::string>().find("common-seed") != std::string::npos);
  CHECK(diagnosis_markdown(out).find("Refits: local") != std::string::npos);
}

TEST_CASE("local refits attribute an engine-level twin on its stored signature, and where they stop short", "[diagnosis][local]") {
  // Rolling resistance at 7.5 sigma (the calibration method's engine-level case,
  // diagnosis_twin_test.cpp, right at all three seeds there). The refit's rolling column is the
  // score test's own common-seed difference. At seeds 5 and 1234 the confirmed steps reach an
  // optimum the delta-BIC rule accepts. At seed 808 the optimum lies far along the ridge where
  // sliding friction climbs down eq 4.1's flat top as rolling resistance rises (the exact fit of
  // the noise-free model gains chi2 14.3 there, at mu_r ~0.28); a chord method from the null
  // reaches a gain of ~2.5 and leaves it unattributed, never attributing another effect. That is
  // the price of "local" (diagnosis.hpp), measured on the quick matrix in docs/diagnosis.md.
  for (unsigned long seed : {5UL, 1234UL, 808UL}) {
    TwinCase c = run_twin_case("rolling_resistance", 7.5, seed, 1, "stylised", "local");
    INFO("seed " << seed << ": verdict " << c.verdict << ", " << c.simulated << " model runs");
    CHECK(c.verdict == (seed == 808UL ? "unattributed" : "rolling_resistance"));
    CHECK(c.selected.size() == (seed == 808UL ? 0U : 1U));
  }
}

TEST_CASE("effects tied with the last refit candidate are refitted too", "[diagnosis][local]") {
  // The quick real-data designs leave the base parameters one direction: four engine and
  // observation effects project onto it with the same score (LMS-1: 34.53 each), and with
  // max_refits 2 the second place went to whichever the library lists first.
  DiagnosisReport rep;
  rep.gap_map.misfit = true;  // the base model is rejected: any effect may be refitted
  auto verdict = [](const std::string& name, double score, double p) {
    EffectVerdict v;
    v.name = name, v.score = score, v.p_value = p, v.dof = 1;
    return v;
  };
  rep.effects = {verdict("polydispersity", 34.5292, 1e-8), verdict("embedding", 37.5, 1e-9), verdict("rolling_resistance", 34.5292, 1e-8),
                 verdict("run_in_adhesion", 26.7, 4e-7), verdict("cohesion", 34.5292, 1e-8)};
  const std::vector<size_t> c = detail::refit_candidates(rep, 2);
  REQUIRE(c.size() == 4);
  CHECK(rep.effects[c[0]].name == "embedding");
  std::set<std::string> tied;
  for (size_t k = 1; k < c.size(); ++k) tied.insert(rep.effects[c[k]].name);
  CHECK(tied == std::set<std::string>{"polydispersity", "rolling_resistance", "cohesion"});
  CHECK(rep.effects[3].reason.find("not among the top 2") != std::string::npos);
  // Without a tie the count holds.
  rep.effects[2].score = 34.0;
  rep.effects[4].score = 33.0;
  CHECK(detail::refit_candidates(rep, 2).size() == 2);
}
