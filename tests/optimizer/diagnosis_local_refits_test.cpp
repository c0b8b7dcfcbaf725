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
  // The gap map after the selection is the accepted fit's: its chi-square is the one the delta BIC
  // was computed from (the prediction's means read through the profiled embedding values, not the
  // values before the last profile).
  const EffectVerdict* emb = nullptr;
  for (const auto& v : loc.effects) if (v.name == "embedding") emb = &v;
  REQUIRE(emb);
  const double log_n = std::log(static_cast<double>(loc.gap_map.entries.size()));
  const double chi2_fit = loc.gap_map.chi2 - emb->delta_bic - static_cast<double>(emb->fitted.size()) * log_n;
  CHECK(loc.gap_map_after.chi2 == Approx(chi2_fit).epsilon(1e-9).margin(1e-9));
  CHECK(loc.gap_map_after.chi2 < loc.gap_map.chi2);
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

TEST_CASE("a significant observation-level effect is refitted beyond max_refits and an engine effect is not", "[diagnosis][local]") {
  // LHS-1's quick report (session 24): embedding first, four effects tied at 20.51, then
  // repose_operator (adjusted p 0.0019) and run_in_adhesion (0.0098), both observation terms the
  // cap of 2 left out, although their refits need no DEM run at their values.
  DiagnosisReport rep;
  rep.gap_map.misfit = true;
  auto verdict = [](const std::string& name, double score, double p, double p_adj, bool dem) {
    EffectVerdict v;
    v.name = name, v.score = score, v.p_value = p, v.p_adjusted = p_adj, v.dof = 1;
    v.significant = p_adj < 0.05, v.needs_dem_runs = dem;
    return v;
  };
  rep.effects = {verdict("embedding", 29.28, 1.9e-7, 1.3e-6, false),     verdict("rolling_resistance", 20.51, 5.9e-6, 4.1e-5, true),
                 verdict("cohesion", 20.51, 5.9e-6, 4.1e-5, true),       verdict("polydispersity", 20.51, 5.9e-6, 4.1e-5, true),
                 verdict("third_body_lift", 20.51, 1.8e-5, 1.2e-4, false), verdict("repose_operator", 13.28, 2.7e-4, 1.9e-3, false),
                 verdict("run_in_adhesion", 12.24, 1.4e-3, 9.8e-3, false), verdict("heap_engine_late", 11.0, 2e-3, 1.2e-2, true),
                 verdict("observation_weak", 3.0, 0.08, 0.4, false)};
  auto names = [&](const std::vector<size_t>& c) {
    std::set<std::string> out;
    for (size_t i : c) out.insert(rep.effects[i].name);
    return out;
  };
  // The cap's five (embedding and the four tied at 20.51; third_body_lift's p differs but its
  // score ties) plus the two flagged observation effects; the flagged engine effect below the cap
  // and the observation effect that is not significant stay out.
  const std::vector<size_t> c = detail::refit_candidates(rep, 2);
  CHECK(names(c) == std::set<std::string>{"embedding", "rolling_resistance", "cohesion", "polydispersity", "third_body_lift",
                                          "repose_operator", "run_in_adhesion"});
  CHECK(rep.effects[7].reason.find("not among the top 2") != std::string::npos);
  CHECK(rep.effects[8].reason.find("not among the top 2") != std::string::npos);
  // An observation effect taken beyond the cap does not tie: an engine effect with its score stays out.
  rep.effects[7].score = 13.28;
  CHECK(names(detail::refit_candidates(rep, 2)).count("heap_engine_late") == 0);
  // At max_refits 1 the ties go (embedding alone by rank) and the flagged observation effects remain.
  CHECK(names(detail::refit_candidates(rep, 1)) ==
        std::set<std::string>{"embedding", "third_body_lift", "repose_operator", "run_in_adhesion"});
  // max_refits 0: no refit at all.
  CHECK(detail::refit_candidates(rep, 0).empty());
}

namespace {

// The reduced lab model with a rough heap: every angle read-out gains amp_deg sin(2 pi mu_s / 0.013),
// the same at every seed. That is the real quick heaps' trouble in miniature: their response to a
// friction change is chaotic beyond what common seeds remove, so a chord over 0.15 of the range
// gets the trend and no step of its direction is reliably downhill. Each heap request is logged
// with its sliding friction, and each stage the diagnosis reports as a marker ("@stage: message").
class RoughHeapEvaluator final : public Evaluator {
 public:
  explicit RoughHeapEvaluator(double amp_deg) : amp_deg_(amp_deg) {}
  Evaluation evaluate(const json& config, const RunContext& context) override {
    Evaluation e = inner_.evaluate(config, context);
    if (config.value("experiment", std::string()) != "reduced_repose") return e;
    const double mu_s = config.at("pairs").at("regolith-regolith").at("sliding_friction").get<double>();
    log.push_back({"", mu_s});
    for (auto& [field, v] : e.result.at("angles_deg").items()) v = v.get<double>() + amp_deg_ * std::sin(2.0 * M_PI * mu_s / 0.013);
    return e;
  }
  DiagnosisOptions options() {
    DiagnosisOptions o;
    o.progress = [this](const DiagnosisProgress& p) {
      if (p.stage_start) log.push_back({"@" + p.stage + ": " + p.message, 0.0});
    };
    return o;
  }
  std::vector<std::pair<std::string, double>> log;  // (marker or "", sliding friction of a heap run)

 private:
  double amp_deg_;
  ReducedLabEvaluator inner_;
};

DiagnosisReport diagnose_rough(const std::string& hidden, double magnitude, unsigned long seed, RoughHeapEvaluator& ev) {
  json j = twin_diagnosis_spec(hidden, magnitude, seed);
  j["refits"] = "local";
  return diagnose(parse_diagnosis_spec(j, ".", JobSpecOptions{false}), ev, ev.options());
}

}  // namespace

TEST_CASE("after two fits whose chord step the DEM refused at every length, later local fits hold the DEM-costing coordinates", "[diagnosis][local]") {
  // Rolling resistance at 7.5 sigma on a rough heap. The LHS-1 real-data diagnosis had 13 of its
  // 14 polishes' chord steps refused at 1, 1/2 and 1/4, at three predictions (30 DEM runs) apiece.
  RoughHeapEvaluator ev(1.0);
  const DiagnosisReport rep = diagnose_rough("rolling_resistance", 7.5, 11, ev);
  INFO("held from '" << rep.chord_held_from << "' after " << rep.chord_refusals << " refusals, " << ev.log.size() << " log entries");
  CHECK(rep.chord_refusals == detail::kChordRefusalsToHold);
  REQUIRE_FALSE(rep.chord_held_from.empty());
  // The attribution survives the hold.
  CHECK(rep.selected == std::vector<std::string>{"rolling_resistance"});
  // Every heap run after the fit where the hold began (from the stage after its last polish of that
  // name, to be safe) is at a sliding friction run before: only effect amplitudes and DEM-free
  // coordinates moved. (That fit itself may have taken a step before its refusal.)
  size_t held = ev.log.size(), from = ev.log.size();
  for (size_t k = 0; k < ev.log.size(); ++k) {
    if (ev.log[k].first == "@" + rep.chord_held_from) held = k;
  }
  for (size_t k = held + 1; k < ev.log.size() && from == ev.log.size(); ++k) {
    if (!ev.log[k].first.empty()) from = k;
  }
  REQUIRE(from < ev.log.size());
  std::set<double> before;
  for (size_t k = 0; k < from; ++k) {
    if (ev.log[k].first.empty()) before.insert(ev.log[k].second);
  }
  int after = 0;
  for (size_t k = from; k < ev.log.size(); ++k) {
    if (!ev.log[k].first.empty()) continue;
    ++after;
    INFO("heap run " << k << " at mu_s " << ev.log[k].second);
    CHECK(before.count(ev.log[k].second) == 1);
  }
  CHECK(after >= 20);  // scans and polishes ran after it (5 seeds each)
  // The report says where the hold began, in JSON and Markdown.
  const json out = to_json(rep);
  CHECK(out.at("chord_held_from") == rep.chord_held_from);
  CHECK(out.at("chord_refusals") == detail::kChordRefusalsToHold);
  CHECK(diagnosis_markdown(out).find("(" + rep.chord_held_from + ") on, every fit held them") != std::string::npos);
}

TEST_CASE("one fit whose chord step is refused at every length does not hold the others", "[diagnosis][local]") {
  // A calibrated incumbent is already the optimum at the chord's resolution, so the base polish's
  // step is refused; that alone holds nothing (the twin here: no gap, no refit).
  RoughHeapEvaluator ev(0.0);
  const DiagnosisReport rep = diagnose_rough("rolling_resistance", 4.0, 5, ev);
  CHECK(rep.chord_refusals == 1);
  CHECK(rep.chord_held_from.empty());
  CHECK(to_json(rep).at("chord_held_from").is_null());
  CHECK(diagnosis_markdown(to_json(rep)).find("held them") == std::string::npos);
}

TEST_CASE("a local polish's chord step must beat the DEM-free step, not only the start", "[diagnosis][local]") {
  // chi-square after each step at lengths 1, 1/2, 1/4; the calls are logged ('c' chord, 'f' DEM-free).
  std::string calls;
  auto table = [&](char tag, std::map<double, double> chi2) {
    return [&calls, tag, chi2](double t) {
      calls += tag;
      return chi2.at(t);
    };
  };
  // The chord improves on the start (100 -> 90) but less than the DEM-free step (70): the DEM-free step.
  detail::LocalStep s = detail::choose_local_step(100.0, table('c', {{1.0, 90.0}, {0.5, 95.0}, {0.25, 99.0}}), table('f', {{1.0, 70.0}, {0.5, 80.0}, {0.25, 90.0}}));
  CHECK(s.kind == detail::LocalStep::kDemFree);
  CHECK(s.length == 1.0);
  CHECK(s.chi2 == 70.0);
  CHECK(calls == "fccc");  // the DEM-free step first (it costs no run), then every chord length
  // The chord beats the DEM-free step at its second length: that chord length.
  calls.clear();
  s = detail::choose_local_step(100.0, table('c', {{1.0, 120.0}, {0.5, 60.0}, {0.25, 99.0}}), table('f', {{1.0, 70.0}, {0.5, 80.0}, {0.25, 90.0}}));
  CHECK(s.kind == detail::LocalStep::kChord);
  CHECK(s.length == 0.5);
  CHECK(s.chi2 == 60.0);
  CHECK(calls == "fcc");
  // The DEM-free step is worse at every length: the bar is the start, as in a held fit.
  s = detail::choose_local_step(100.0, table('c', {{1.0, 98.0}, {0.5, 95.0}, {0.25, 99.0}}), table('f', {{1.0, 101.0}, {0.5, 100.5}, {0.25, 100.0}}));
  CHECK(s.kind == detail::LocalStep::kChord);
  CHECK(s.length == 1.0);
  // The DEM-free step better only at 1/4: that length is its candidate.
  s = detail::choose_local_step(100.0, table('c', {{1.0, 120.0}, {0.5, 110.0}, {0.25, 105.0}}), table('f', {{1.0, 101.0}, {0.5, 100.5}, {0.25, 97.0}}));
  CHECK(s.kind == detail::LocalStep::kDemFree);
  CHECK(s.length == 0.25);
  // Nothing below the start: no step, the start's chi-square.
  s = detail::choose_local_step(100.0, table('c', {{1.0, 120.0}, {0.5, 110.0}, {0.25, 105.0}}), table('f', {{1.0, 101.0}, {0.5, 100.5}, {0.25, 100.0}}));
  CHECK(s.kind == detail::LocalStep::kNone);
  CHECK(s.chi2 == 100.0);
  // A held fit (no DEM-free alternative): the first chord length below the start.
  s = detail::choose_local_step(100.0, table('c', {{1.0, 120.0}, {0.5, 99.0}, {0.25, 50.0}}), {});
  CHECK(s.kind == detail::LocalStep::kChord);
  CHECK(s.length == 0.5);
}
