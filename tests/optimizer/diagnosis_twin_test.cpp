#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <set>

#include "optimizer/calibration.hpp"
#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/diagnosis/twin.hpp"
#include "optimizer/diagnosis/twin_design.hpp"

using namespace regocal;

// Twins on the reduced lab model (optimizer/diagnosis/reduced_lab.hpp): a hidden effect moves the
// targets it acts on by m measurement sigma (RMS), noise is added, and the base model is
// diagnosed. The noise seeds are those of the quick matrix's cells (seed 11 + 7919 * cell).

namespace {

// An independent reference for the diagnosis's fits: the noise-free reduced model evaluated
// directly and its chi-square minimised by multistart BOBYQA (optimizer/diagnosis/twin_design.hpp,
// which `regocal design` uses too; none of the diagnosis's own fitting code).
using ExactFit = TwinExactFit;

// The real-data specs' hold-out on a twin's spec: the early pin masses (R2, R6) predicted from a
// fit to every other target.
void add_early_mass_holdout(json& j) {
  json fit = json::array();
  for (const auto& t : j["job"]["targets"]) {
    if (t["name"] != "mass R2" && t["name"] != "mass R6") fit.push_back(t["name"]);
  }
  j["holdouts"] = json::array({{{"name", "early wear from late"}, {"fit", fit}, {"predict", {"mass R2", "mass R6"}}}});
}

// Diagnoses a twin's spec (JSON of twin_diagnosis_spec) with `ev`, default options.
DiagnosisReport diagnose_spec(const json& twin_spec, Evaluator& ev) {
  return diagnose(parse_diagnosis_spec(twin_spec, ".", JobSpecOptions{false}), ev, {});
}

}  // namespace

TEST_CASE("the refits reach the likelihood optimum and a nested refit never ends worse than its base", "[diagnosis][twin][local]") {
  // Embedding at 2 sigma (quick-matrix cell 16): its score is significant, so every effect is
  // refitted. Before the polish on the real predictions the surrogate-only refit gained chi2 11.2
  // where the optimum gains 13.1 (delta BIC 5.2 instead of 7.1: a missed verdict), and several
  // nested refits ended below their base (negative chi-square gains, down to -1.5). Both refit
  // methods (DiagnosisSpec::refits): a calibration per refit, and the local steps on the stored
  // Jacobians (diagnosis_local_refits_test.cpp).
  const std::string method = GENERATE(as<std::string>{}, "calibration", "local");
  INFO("refits: " << method);
  json j = twin_diagnosis_spec("embedding", 2.0, 11 + 7919 * 16);
  j["refits"] = method;
  ReducedLabEvaluator ev;
  DiagnosisReport r = diagnose_spec(j, ev);
  ExactFit exact(j);
  for (const auto& e : r.gap_map.entries) exact.sigma.push_back(e.sigma_total);
  const double ln_n = std::log(static_cast<double>(exact.measured.size()));
  const double base = exact.best_chi2(nullptr);
  // The base polish: the diagnosis's base chi-square (one 5-seed sample) is within seed noise of the optimum.
  CHECK(r.gap_map.chi2 == Approx(base).margin(1.5));
  int refitted = 0;
  for (const auto& v : r.effects) {
    if (!v.refitted) continue;
    ++refitted;
    const Effect* eff = exact.effect(v.name);
    REQUIRE(eff);
    const double k = static_cast<double>(eff->parameters.size());
    const double gain = v.delta_bic + k * ln_n, exact_gain = base - exact.best_chi2(eff);
    INFO(v.name << ": chi2 gain " << gain << ", exact " << exact_gain);
    CHECK(gain >= -1e-6);                           // nested: never worse than the model it extends
    CHECK(gain == Approx(exact_gain).margin(1.5));  // the optimum, up to the 5-seed sampling noise
  }
  CHECK(refitted == 7);
  REQUIRE_FALSE(r.selected.empty());
  CHECK(r.selected.front() == "embedding");
}

TEST_CASE("twin noncentrality: what the base parameters leave of each hidden effect at 2 sigma", "[diagnosis][twin]") {
  // lambda = base-model chi-square at its optimum on noise-free twin data: the signal left after
  // sliding friction, pin friction and the wear coefficient re-fit. An effect is accepted when its
  // chi-square gain passes 6 + k ln 20 (9.0 for one parameter, 12.0 with a shape parameter); the
  // gain is ~ noncentral chi-square(lambda), so lambda well below the threshold bounds the recall
  // of its cell whatever the optimizer does (docs/diagnosis.md, "Why cells are missed").
  auto lambda = [](const std::string& hidden) {
    ExactFit f(twin_noise_free_spec(hidden, 2.0));
    f.model_sigma();
    return f.best_chi2(nullptr);
  };
  CHECK(lambda("none") == Approx(0.0).margin(1e-6));
  CHECK(lambda("rolling_resistance") == Approx(2.23).margin(0.2));  // 2 sigma RMS on 4 targets = 16; 86 % absorbed
  CHECK(lambda("cohesion") == Approx(1.24).margin(0.2));
  CHECK(lambda("repose_operator") == Approx(3.37).margin(0.2));     // one target moved by 2 sigma: at most 4
  CHECK(lambda("embedding") == Approx(11.1).margin(0.5));
  CHECK(lambda("third_body_lift") == Approx(9.9).margin(0.5));
  CHECK(lambda("polydispersity") == Approx(14.9).margin(0.5));
  CHECK(lambda("run_in_adhesion") == Approx(15.6).margin(0.5));
  // Rolling resistance grows out of reach of sliding friction only when sliding friction would
  // have to climb the flat top of the repose law (eq 4.1): not monotonic in between.
  auto rolling = [](double m) {
    ExactFit f(twin_noise_free_spec("rolling_resistance", m));
    f.model_sigma();
    return f.best_chi2(nullptr);
  };
  CHECK(rolling(4.0) == Approx(5.54).margin(0.3));
  CHECK(rolling(6.0) == Approx(7.26).margin(0.3));
  CHECK(rolling(7.5) == Approx(24.8).margin(1.0));
}

TEST_CASE("twin noncentrality on the reduced model refitted to the engine", "[diagnosis][twin]") {
  // The same lambda with the engine set (reduced_lab.hpp: signatures and seed scatter fitted to the
  // DEM's own heaps, bench/reduced_lab_signatures.sh; docs/diagnosis.md "The reduced model refitted
  // to the engine" has both tables). On the engine's heaps rolling resistance and cohesion lift the
  // three angles almost as sliding friction does (per degree of h/r: bottom 1.07 / 1.40 / 1.32, apex
  // 1.01 / 0.86 / 1.06), and only the packing tells them apart (-0.0020 / -0.0018 / -0.0053 per
  // degree, against a sigma of 0.005): sliding friction absorbs ~95 % of either at 2 sigma.
  auto lambda = [](const std::string& hidden, double m) {
    ExactFit f(twin_noise_free_spec(hidden, m, "engine"));
    f.model_sigma();
    return f.best_chi2(nullptr);
  };
  CHECK(lambda("none", 2.0) == Approx(0.0).margin(1e-6));
  CHECK(lambda("rolling_resistance", 2.0) == Approx(0.85).margin(0.1));  // stylised: 2.23
  CHECK(lambda("rolling_resistance", 4.0) == Approx(1.89).margin(0.2));  // stylised: 5.54
  CHECK(lambda("cohesion", 2.0) == Approx(0.90).margin(0.1));            // stylised: 1.24
  CHECK(lambda("cohesion", 4.0) == Approx(2.07).margin(0.2));            // stylised: 6.49
  // The engine's size-width effect is weak: the prior's w = 0.6 moves the targets by 1.39 sigma
  // RMS, so 2 and 4 sigma are not reached and give the same lambda.
  double achieved = 0;
  twin_diagnosis_spec("polydispersity", 4.0, 1, &achieved, nullptr, "engine");
  CHECK(achieved == Approx(1.39).margin(0.02));
  CHECK(lambda("polydispersity", 2.0) == Approx(5.70).margin(0.3));
  CHECK(lambda("polydispersity", 4.0) == Approx(5.70).margin(0.3));
  CHECK(lambda("repose_operator", 2.0) == Approx(2.88).margin(0.2));
  // The pin's observation-level effects do not see the repose coefficients.
  CHECK(lambda("embedding", 2.0) == Approx(11.1).margin(0.5));
  CHECK(lambda("run_in_adhesion", 2.0) == Approx(15.6).margin(0.5));
}

TEST_CASE("the incumbent's standard errors are the Gauss-Newton errors of the whitened targets", "[diagnosis][twin]") {
  // Independent reference: the noise-free reduced model's Jacobian at the diagnosis's incumbent
  // (central differences in unit coordinates, whitened by sigma_total without the surrogate term),
  // covariance (J'J)^-1. The diagnosis differentiates seed means (5 seeds of the reduced model's
  // scatter) with one-sided steps of 0.05, so agreement within 35 % is what it can promise.
  json j = twin_diagnosis_spec("none", 0.0, 303);
  ReducedLabEvaluator ev;
  DiagnosisReport r = diagnose_spec(j, ev);
  ExactFit f(j);
  f.model_sigma();
  const auto& ps = f.spec.job.parameters;
  REQUIRE(r.incumbent.size() == ps.size());
  std::vector<double> theta;
  for (const auto& v : r.incumbent) theta.push_back(v.value);
  const Eigen::Index n = static_cast<Eigen::Index>(f.sigma.size()), d = static_cast<Eigen::Index>(ps.size());
  Eigen::MatrixXd J(n, d);
  for (Eigen::Index k = 0; k < d; ++k) {
    const auto& p = ps[static_cast<size_t>(k)];
    const double u = to_unit(p, theta[static_cast<size_t>(k)]), h = 0.02;
    std::vector<double> lo = theta, hi = theta;
    lo[static_cast<size_t>(k)] = from_unit(p, u - h);
    hi[static_cast<size_t>(k)] = from_unit(p, u + h);
    std::vector<double> ylo = f.model(lo, nullptr, {}), yhi = f.model(hi, nullptr, {});
    for (Eigen::Index i = 0; i < n; ++i) J(i, k) = (yhi[static_cast<size_t>(i)] - ylo[static_cast<size_t>(i)]) / (2 * h) / f.sigma[static_cast<size_t>(i)];
  }
  const Eigen::MatrixXd cov = (J.transpose() * J).inverse();
  for (Eigen::Index k = 0; k < d; ++k) {
    const auto& p = ps[static_cast<size_t>(k)];
    const double u = to_unit(p, theta[static_cast<size_t>(k)]);
    const double slope = std::abs(from_unit(p, u + 1e-4) - from_unit(p, u)) / 1e-4;
    const double reference = std::sqrt(cov(k, k)) * slope;
    INFO(p.name << ": diagnosis " << r.incumbent[static_cast<size_t>(k)].stderr_ << ", reference " << reference);
    CHECK(std::isfinite(r.incumbent[static_cast<size_t>(k)].stderr_));
    CHECK(r.incumbent[static_cast<size_t>(k)].stderr_ == Approx(reference).epsilon(0.35));
  }
}

namespace {
// The reduced lab model, except that any repose run with rolling friction above 0.3 "blows up" the
// way an engine run does (SimulationError): the rolling-resistance refit explores its whole prior
// range (0-0.5), its score-test Jacobian only steps 0.025 off the null.
class BlowsUpAboveRolling03 final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext& context) override {
    const json* mu_r = find_result_field(config, "pairs.regolith-regolith.rolling_friction");
    if (mu_r && mu_r->is_number() && mu_r->get<double>() > 0.3) {
      ++blow_ups;
      throw SimulationError("particle escaping at huge speed (test)");
    }
    return inner.evaluate(config, context);
  }
  ReducedLabEvaluator inner;
  int blow_ups = 0;
};

// Blows up on every run once `armed` (set from the progress callback when a stage begins).
class BlowsUpWhenArmed final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext& context) override {
    if (armed) throw SimulationError("particle escaping at huge speed (test)");
    return inner.evaluate(config, context);
  }
  ReducedLabEvaluator inner;
  bool armed = false;
};

// Records every wear coefficient the "DEM" is asked to run with.
class RecordsWearCoefficient final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext& context) override {
    if (const json* k = find_result_field(config, "wear.volume_per_shear_work_m3_J")) seen.insert(k->get<double>());
    return inner.evaluate(config, context);
  }
  ReducedLabEvaluator inner;
  std::set<double> seen;
};
}  // namespace

TEST_CASE("a refit whose DEM run blows up is reported and the diagnosis goes on", "[diagnosis][twin]") {
  json j = twin_diagnosis_spec("polydispersity", 4.0, 11 + 7919 * 8);
  BlowsUpAboveRolling03 ev;
  DiagnosisReport r = diagnose_spec(j, ev);
  REQUIRE(ev.blow_ups > 0);
  REQUIRE_FALSE(r.selected.empty());
  CHECK(r.selected.front() == "polydispersity");
  bool reported = false;
  for (const auto& v : r.effects) {
    if (v.name != "rolling_resistance") continue;
    INFO("rolling_resistance: " << v.reason);
    CHECK_FALSE(v.accepted);
    reported = v.reason.rfind("refit stopped: ", 0) == 0 && v.reason.find("huge speed") != std::string::npos;
  }
  CHECK(reported);
}

TEST_CASE("a held-out refit whose DEM run blows up is reported and the diagnosis finishes", "[diagnosis][twin]") {
  json j = twin_diagnosis_spec("embedding", 4.0, 11 + 7919 * 17);
  add_early_mass_holdout(j);
  BlowsUpWhenArmed ev;
  DiagnosisOptions o;
  o.progress = [&](const DiagnosisProgress& p) { ev.armed = ev.armed || p.stage == "holdout"; };
  DiagnosisReport r = diagnose(parse_diagnosis_spec(j, ".", JobSpecOptions{false}), ev, o);
  REQUIRE(ev.armed);
  // Acceptance needs the held-out gap to shrink: not judged, so nothing is accepted, and why is said.
  CHECK(r.selected.empty());
  bool said = false;
  for (const auto& v : r.effects) said = said || v.reason.rfind("held-out refit stopped: ", 0) == 0;
  CHECK(said);
  REQUIRE(r.holdouts.size() == 1);
  CHECK(r.holdouts[0].stopped.find("huge speed") != std::string::npos);
  CHECK(std::isnan(r.holdouts[0].shrinkage));
  const json out = to_json(r);
  CHECK(out["holdouts"][0]["stopped"].get<std::string>().rfind("held-out refit stopped: ", 0) == 0);
}

TEST_CASE("the diagnosis reports each stage's runs and the time left in it", "[diagnosis][twin][progress]") {
  const json j = twin_diagnosis_spec("embedding", 4.0, 11 + 7919 * 17);
  const DiagnosisSpec spec = parse_diagnosis_spec(j, ".", JobSpecOptions{false});
  const int runs_per_prediction = static_cast<int>(target_experiments(spec.job).size()) * spec.seeds;
  ReducedLabEvaluator ev;
  std::vector<DiagnosisProgress> seen;
  DiagnosisOptions o;
  o.progress = [&](const DiagnosisProgress& p) { seen.push_back(p); };
  const DiagnosisReport rep = diagnose(spec, ev, o);
  REQUIRE(seen.size() > 10);
  // The report's runs by stage add up to its counts, each stage named once, in the order it first ran.
  int requested = 0, simulated = 0;
  std::vector<std::string> first_run;
  for (const auto& p : seen) {
    if (p.stage_start && std::find(first_run.begin(), first_run.end(), p.stage) == first_run.end()) first_run.push_back(p.stage);
  }
  std::vector<std::string> order;
  for (const auto& st : rep.runs_by_stage) {
    INFO("stage " << st.stage);
    CHECK(st.requested > 0);
    CHECK(st.simulated <= st.requested);
    CHECK(std::find(order.begin(), order.end(), st.stage) == order.end());
    order.push_back(st.stage);
    requested += st.requested;
    simulated += st.simulated;
  }
  CHECK(requested == rep.evaluations);
  CHECK(simulated == rep.evaluations - rep.cached);
  for (const char* s : {"base", "seeds", "jacobian", "polish", "refit"}) {
    INFO("stage " << s);
    CHECK(std::find(order.begin(), order.end(), s) != order.end());
  }
  // A subsequence of the order in which the stages first started (a stage without runs is absent).
  size_t at = 0;
  for (const auto& st : order) {
    while (at < first_run.size() && first_run[at] != st) ++at;
    CHECK(at < first_run.size());
  }
  const json j_rep = to_json(rep);
  REQUIRE(j_rep.at("runs_by_stage").size() == rep.runs_by_stage.size());
  CHECK(j_rep["runs_by_stage"][0]["stage"] == rep.runs_by_stage[0].stage);
  std::set<std::string> started, with_calibration_estimate, with_planned_estimate;
  for (size_t i = 0; i < seen.size(); ++i) {
    const DiagnosisProgress& p = seen[i];
    INFO("report " << i << ": [" << p.stage << "] " << p.message << ", runs " << p.stage_runs_done << "/" << p.stage_runs_planned);
    if (i > 0) CHECK(p.elapsed_s >= seen[i - 1].elapsed_s);
    CHECK(p.stage_runs_done <= p.stage_runs_planned);
    if (p.stage_start) {
      started.insert(p.stage);
      CHECK(p.stage_runs_done == 0);
    } else {
      CHECK(p.stage == seen[i - 1].stage);  // an update belongs to the stage last started
    }
    if (p.stage == "seeds") CHECK(p.stage_runs_planned == runs_per_prediction);
    if (p.stage == "jacobian" && p.message == "base parameters") {
      CHECK(p.stage_runs_planned == static_cast<int>(spec.job.parameters.size()) * runs_per_prediction);
    }
    if (p.stage == "polish") CHECK(p.stage_runs_planned % runs_per_prediction == 0);
    if (p.stage_seconds_left >= 0) (p.stage_runs_planned > 0 ? with_planned_estimate : with_calibration_estimate).insert(p.stage);
    // A stage's last report (the next one starts a stage): a planned stage of the seeds or the
    // base Jacobian has run all it planned.
    const bool last = i + 1 == seen.size() || seen[i + 1].stage_start;
    if (last && (p.stage == "seeds" || (p.stage == "jacobian" && p.message == "base parameters"))) {
      CHECK(p.stage_runs_done == p.stage_runs_planned);
    }
  }
  for (const char* s : {"base", "seeds", "jacobian", "polish", "refit"}) {
    INFO("stage " << s);
    CHECK(started.count(s) == 1);
  }
  // The calibrations (base model, refits) pass their own estimate on; the planned stages estimate
  // from the runs simulated so far.
  CHECK(with_calibration_estimate.count("base") == 1);
  CHECK(with_calibration_estimate.count("refit") == 1);
  CHECK(with_planned_estimate.count("jacobian") == 1);
  CHECK(with_planned_estimate.count("polish") == 1);
}

TEST_CASE("a transfer predicts one data set from another's fitted model", "[diagnosis][twin]") {
  // Source: a data set with embedding (4 sigma); target: another noise realisation of the same
  // truth. The pin friction and wear coefficient transfer; the source's final model (embedding
  // accepted, with its fitted mass and length) must predict the target's pin mass far better than
  // its base model (the base has no early mass gain).
  ReducedLabEvaluator ev;
  const json source = to_json(diagnose_spec(twin_diagnosis_spec("embedding", 4.0, 11 + 7919 * 17), ev));
  REQUIRE(source["selected"] == json::array({"embedding"}));
  json j = twin_diagnosis_spec("embedding", 4.0, 4242);
  const std::vector<std::string> mass = {"mass R2", "mass R6", "mass R15", "mass R30"};
  j["transfers"] = json::array({{{"name", "pin wear from the source"}, {"parameters", {"mu_pin", "k_wear"}}, {"predict", mass}}});
  const DiagnosisSpec spec = parse_diagnosis_spec(j, ".", JobSpecOptions{false});
  DiagnosisOptions o;
  o.transfer_source = &source;
  DiagnosisReport r = diagnose(spec, ev, o);
  REQUIRE(r.holdouts.size() == 1);
  const HoldoutResult& t = r.holdouts[0];
  INFO("transfer: chi2 " << t.chi2_base << " -> " << t.chi2_effect << ", G " << t.shrinkage << ", RMSE " << t.rmse_before_all << " -> "
                         << t.rmse_after_all << " g; " << t.stopped);
  CHECK(t.kind == "transfer");
  CHECK(t.stopped.empty());
  CHECK(t.chi2_effect < 0.5 * t.chi2_base);
  CHECK(t.shrinkage > 0.5);
  CHECK(t.rmse_after_all < 0.5 * t.rmse_before_all);
  CHECK(t.unit == "g");
  // The values used are the source's: its base mu_pin first, then the embedding fit.
  REQUIRE(t.transferred.size() >= 4);
  CHECK(t.transferred[0].name == "mu_pin");
  CHECK(t.transferred[0].value == Approx(source["incumbent"][1]["value"].get<double>()));
  CHECK(t.transferred[2].name == "embedding.saturation_mass_g");
  // Without a source the transfer is reported as not run, and the rest of the diagnosis stands.
  DiagnosisReport none = diagnose(spec, ev, {});
  REQUIRE(none.holdouts.size() == 1);
  CHECK(none.holdouts[0].stopped.find("--transfer-from") != std::string::npos);
  CHECK(none.selected == r.selected);
  // Bad names are refused with the field named.
  j["transfers"][0]["parameters"] = {"mu_nope"};
  try {
    parse_diagnosis_spec(j, ".", JobSpecOptions{false});
    FAIL("unknown transfer parameter accepted");
  } catch (const ConfigError& e) {
    CHECK(e.field() == "transfers[0].parameters");
  }
}

TEST_CASE("a linear wear coefficient runs the DEM at its reference only and fits like a searched one", "[diagnosis][twin]") {
  // "solve": "linear" in the job (as the calibration jobs do): the pin runs at k0 and the mass and
  // displacement fields are scaled by k / k0; the reduced model's wear is exactly linear in k, so
  // the diagnosis must reach the verdict and the k of the searched parameter.
  json j = twin_diagnosis_spec("embedding", 4.0, 11 + 7919 * 17);
  RecordsWearCoefficient searched_ev;
  DiagnosisReport searched = diagnose_spec(j, searched_ev);
  CHECK(searched_ev.seen.size() > 10);  // searched: the DEM runs at every k the fits try
  json& k = j["job"]["parameters"][2];
  REQUIRE(k["name"] == "k_wear");
  k["solve"] = "linear";
  for (auto& t : j["job"]["targets"]) {
    const std::string f = t["field"];
    if (f.rfind("predicted_mass_change_g", 0) == 0 || f.rfind("predicted_pin_displacement_m", 0) == 0) t["depends_linearly_on"] = "k_wear";
  }
  const DiagnosisSpec spec = parse_diagnosis_spec(j, ".", JobSpecOptions{false});
  REQUIRE(spec.linear.size() == 1);
  CHECK(spec.linear[0].reference == Approx(1e-11));  // the pin config's value
  RecordsWearCoefficient linear_ev;
  DiagnosisReport linear = diagnose(spec, linear_ev, {});
  REQUIRE(linear_ev.seen.size() == 1);
  CHECK(*linear_ev.seen.begin() == Approx(1e-11));
  REQUIRE(linear.selected.size() == 1);
  CHECK(linear.selected == searched.selected);
  auto k_of = [](const DiagnosisReport& r) {
    for (const auto& p : r.final_parameters) if (p.name == "k_wear") return p;
    return FittedValue{};
  };
  const FittedValue kl = k_of(linear), ks = k_of(searched);
  INFO("k linear " << kl.value << " +- " << kl.stderr_ << ", searched " << ks.value << " +- " << ks.stderr_);
  // The two fits differ by the seed scatter drawn (2 % of the wear); the truth is 8e-12.
  CHECK(kl.value == Approx(ks.value).epsilon(0.05));
  CHECK(std::abs(kl.value - 8e-12) < 3.0 * kl.stderr_);
  CHECK(linear.evaluations > 0);
}

TEST_CASE("polish_steps is read and checked", "[diagnosis][twin]") {
  json j = twin_diagnosis_spec("none", 0.0, 1);
  CHECK(parse_diagnosis_spec(j, ".", JobSpecOptions{false}).polish_steps == 4);
  j["polish_steps"] = 0;
  CHECK(parse_diagnosis_spec(j, ".", JobSpecOptions{false}).polish_steps == 0);
  j["polish_steps"] = 21;
  try {
    parse_diagnosis_spec(j, ".", JobSpecOptions{false});
    FAIL("polish_steps 21 accepted");
  } catch (const ConfigError& e) {
    CHECK(e.field() == "polish_steps");
  }
}

TEST_CASE("a polydispersity twin (engine level, 4 sigma) is attributed to polydispersity", "[diagnosis][twin]") {
  // An engine-level effect (the size distribution: new DEM runs; here the reduced model's) at the
  // magnitude of the quick matrix. Measured at 4 sigma: right at the noise seeds 63363, 5, 77, 1234.
  TwinCase c = run_twin_case("polydispersity", 4.0, 11 + 7919 * 8);
  INFO("verdict " << c.verdict << ", achieved " << c.achieved << " sigma (peak " << c.peak << "), truth score p " << c.top_score_p);
  CHECK(c.achieved == Approx(4.0).epsilon(0.02));
  CHECK(c.gap_flagged);
  REQUIRE(c.selected.size() == 1);
  CHECK(c.verdict == "polydispersity");
}

TEST_CASE("a rolling-resistance twin (engine level, 7.5 sigma) is attributed to rolling resistance", "[diagnosis][twin]") {
  // The engine-level case. At 2 and 4 sigma sliding friction imitates 86 % of rolling
  // resistance's signature (lambda 2.2 and 5.5 against a gain threshold of 9, noncentrality test
  // above): no test can attribute it there. At 7.5 sigma lambda is 24.8: sliding friction would
  // have to climb the flat top of eq 4.1. Measured (session 4, 8 noise seeds each): right at 8 of 8
  // seeds at 7.5 sigma, 7 of 8 at 7 sigma, 3 of 8 at 6.5 sigma (the others unattributed, one cohesion).
  for (unsigned long seed : {5UL, 1234UL, 808UL}) {
    TwinCase c = run_twin_case("rolling_resistance", 7.5, seed);
    INFO("seed " << seed << ": verdict " << c.verdict << ", achieved " << c.achieved << " sigma (peak " << c.peak << ")");
    CHECK(c.achieved == Approx(7.5).epsilon(0.02));
    REQUIRE(c.selected.size() == 1);
    CHECK(c.verdict == "rolling_resistance");
  }
}

TEST_CASE("an embedding twin (observation level, 4 sigma) is attributed to embedding", "[diagnosis][twin]") {
  TwinCase c = run_twin_case("embedding", 4.0, 11 + 7919 * 17);
  INFO("verdict " << c.verdict << ", achieved " << c.achieved << " sigma, truth score p " << c.top_score_p);
  REQUIRE(c.selected.size() == 1);
  CHECK(c.verdict == "embedding");
  CHECK(c.top_score_p < 1e-6);
}

TEST_CASE("a hold-out that predicts no target an effect acts on does not judge it", "[diagnosis][twin]") {
  // Run-in adhesion (a friction term) hidden at 4 sigma, and the real-data specs' hold-out: the
  // early pin masses predicted from the rest. The masses are not the effect's, so that hold-out
  // cannot test it; its shrinkage would be the refit's other coordinates at work (G = -3e-8 on the
  // standard LHS-1 heap rejected run-in adhesion; +0.005 on the quick LMS-1 one accepted it).
  json j = twin_diagnosis_spec("run_in_adhesion", 4.0, 11 + 7919 * 17);
  add_early_mass_holdout(j);
  ReducedLabEvaluator ev;
  DiagnosisReport r = diagnose_spec(j, ev);
  bool seen_run_in = false, seen_embedding = false;
  for (const auto& v : r.effects) {
    INFO(v.name << ": " << v.reason);
    if (v.name == "run_in_adhesion") {
      seen_run_in = true;
      REQUIRE(v.refitted);
      CHECK_FALSE(v.heldout_tested);
      CHECK(std::isnan(v.heldout_shrinkage));
      CHECK(v.accepted);
      CHECK(v.reason.find("no hold-out predicts a target it acts on") != std::string::npos);
    }
    // Embedding acts on the pin masses: when its refit reaches the hold-out, the hold-out tests it.
    if (v.name == "embedding" && v.bic_ok && v.bounds_ok && v.groups_ok) {
      seen_embedding = true;
      CHECK(v.heldout_tested);
      CHECK(std::isfinite(v.heldout_shrinkage));
    }
  }
  CHECK(seen_run_in);
  REQUIRE_FALSE(r.selected.empty());
  CHECK(r.selected.front() == "run_in_adhesion");
  INFO("embedding judged by the hold-out: " << seen_embedding);
}

TEST_CASE("a null twin is not flagged and nothing is attributed", "[diagnosis][twin]") {
  TwinCase c = run_twin_case("none", 0.0, 303);
  INFO("verdict " << c.verdict);
  CHECK_FALSE(c.gap_flagged);
  CHECK(c.verdict == "unattributed");
}

TEST_CASE("each effect's reported sensitivity is its response at the incumbent", "[diagnosis][twin]") {
  // The report's `sensitivity` is the score test's finite difference at the null. Against the
  // noise-free reduced model at the incumbent, within the seed scatter (0.4 deg per angle) of the
  // 5-seed means: the operator term reads 0.2 x (bottom - h/r) of the stored heaps (sd 0.05 deg,
  // tolerance 4 sd), an engine effect differences two 5-seed means (sd 0.25 deg, tolerance 4 sd).
  const json js = twin_diagnosis_spec("none", 0.0, 303);
  ExactFit exact(js);
  ReducedLabEvaluator ev;
  const DiagnosisReport rep = diagnose_spec(js, ev);
  std::vector<double> theta;
  for (const auto& f : rep.incumbent) theta.push_back(f.value);
  const std::vector<double> base = exact.model(theta, nullptr, {});
  auto verdict = [&](const std::string& name) -> const EffectVerdict& {
    for (const auto& v : rep.effects) if (v.name == name) return v;
    FAIL("no verdict for " << name);
    return rep.effects.front();
  };
  const auto n = exact.spec.job.targets.size();
  {
    const EffectVerdict& v = verdict("repose_operator");
    REQUIRE(v.sensitivity.size() == 1);
    const EffectSensitivity& s = v.sensitivity[0];
    CHECK(s.parameter == "operator_weight");
    CHECK(s.step == Approx(0.2));  // 10 % of the prior range [-0.5, 1.5] from the null 0
    const std::vector<double> y = exact.model(theta, exact.effect("repose_operator"), {s.step});
    REQUIRE(s.shift.size() >= n);
    int moved = 0;
    for (size_t i = 0; i < n; ++i) {
      INFO(s.targets[i]);
      CHECK(s.targets[i] == exact.spec.job.targets[i].name);
      CHECK(s.shift[i] == Approx(y[i] - base[i]).margin(0.2));
      moved += std::abs(s.shift[i]) > 1e-6;
    }
    CHECK(moved == 1);  // the operator moves the bottom-slope reading only
  }
  {
    const EffectVerdict& v = verdict("rolling_resistance");
    REQUIRE(v.sensitivity.size() == 1);
    const EffectSensitivity& s = v.sensitivity[0];
    CHECK(s.step == Approx(0.05));  // mu_r: 10 % of [0, 0.5]
    const std::vector<double> y = exact.model(theta, exact.effect("rolling_resistance"), {s.step});
    double largest = 0;
    for (size_t i = 0; i < n; ++i) {
      INFO(s.targets[i] << ": reported " << s.shift[i] << ", noise-free " << y[i] - base[i]);
      if (s.units[i] == "deg") CHECK(std::abs(s.shift[i] - (y[i] - base[i])) < 1.0);
      CHECK(s.shift_sigma[i] * rep.gap_map.entries[i].sigma_total == Approx(s.shift[i]).margin(1e-12));
      largest = std::max(largest, std::abs(y[i] - base[i]));
    }
    CHECK(largest > 1.5);  // the heap angles move by degrees (h/r: 8 (1 - exp(-0.25)) = 1.77 deg)
  }
}

TEST_CASE("the quick twin matrix meets the false-flag and wrong-attribution targets", "[diagnosis][twin][matrix]") {
  // `regocal diagnose-twin --quick`: one noise realisation per (effect, magnitude) cell. Issue
  // targets: recall >= 0.8 at 2 sigma, false flags <= 5 %, confident wrong <= 10 %. Reached (and
  // asserted): recall 0.57 at 2 sigma (4 of 7), 0.71 at 4 sigma (5 of 7), no false flag, no wrong
  // attribution of 24 (the calibration method's refits: 1 wrong). The 2-sigma target is NOT met and is not reachable on this target design: the
  // noise-free noncentralities (test above, docs/diagnosis.md "Why cells are missed") put the
  // recall ceiling at ~0.38 at 2 sigma (full matrix, 5 realisations: 0.46).
  // With local refits (session 21; measured in session 20: the same verdict in every right cell as
  // the calibration method, which made the one wrong attribution, at 25 s of CPU against 299 s).
  // The calibration method's refits are tested on the optimum test above.
  TwinOptions o;
  o.refits = "local";
  TwinReport r = run_twin_matrix(o);
  REQUIRE(r.recall.size() == 3);
  INFO("recall " << r.recall[0].second << " " << r.recall[1].second << " " << r.recall[2].second << ", false flags "
                 << r.false_flag_rate << ", wrong " << r.wrong_attribution_rate);
  CHECK(r.recall[1].second >= 0.57);
  CHECK(r.recall[2].second >= 0.71);
  CHECK(r.false_flag_rate <= 0.05);
  CHECK(r.wrong_attribution_rate <= 0.10);
}

