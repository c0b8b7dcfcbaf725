#include <catch2/catch.hpp>

#include <cmath>
#include <algorithm>
#include <functional>
#include <limits>
#include <map>
#include <vector>

#include "optimizer/baselines.hpp"
#include "optimizer/calibration.hpp"
#include "optimizer/linear_parameter.hpp"
#include "optimizer/random.hpp"

using namespace regocal;

namespace {

// An analytic stand-in for a DEM experiment: result fields are smooth functions of config keys,
// with seeded Gaussian "seed-to-seed" scatter of `noise_sd`, and every request is counted.
class AnalyticEvaluator final : public Evaluator {
 public:
  using Model = std::function<json(const json& params)>;
  AnalyticEvaluator(Model model, double noise_sd) : model_(std::move(model)), noise_sd_(noise_sd) {}
  Evaluation evaluate(const json& config, const RunContext&) override {
    ++calls;
    ++requests[config.dump()];
    json result = model_(config.at("params"));
    if (noise_sd_ > 0.0) {
      // The noise depends on the config (seed and parameters), as a DEM run's would.
      SeededRandom rng(std::hash<std::string>{}(config.dump()));
      for (auto& [k, v] : result.items()) {
        if (v.is_number()) v = v.get<double>() + noise_sd_ * rng.normal();
      }
    }
    return Evaluation{result, false, ""};
  }
  int calls = 0;
  std::map<std::string, int> requests;

 private:
  Model model_;
  double noise_sd_;
};

json twin_result(const json& p) {
  double a = p.at("a"), b = p.at("b"), c = p.at("c");
  return json{{"y1", 10.0 * a + 2.0 * b + c},
              {"y2", a * b + 3.0 * c * c},
              {"y3", 4.0 * std::exp(-a) + 2.0 * std::log(c) + 0.5 * b},
              {"y4", a * a + b / c}};
}

json twin_job(double a, double b, double c, double sigma) {
  json truth = twin_result({{"a", a}, {"b", b}, {"c", c}});
  json targets = json::array();
  for (const char* f : {"y1", "y2", "y3", "y4"}) {
    targets.push_back({{"name", f}, {"experiment", "twin"}, {"field", f}, {"value", truth[f]}, {"sigma", sigma}, {"unit", "1"}});
  }
  return json{{"name", "twin"},
              {"simulant", "analytic"},
              {"experiments", {{"twin", {{"experiment", "twin"}, {"seed", 1}, {"params", {{"a", 0.5}, {"b", 3.0}, {"c", 1.0}}}}}}},
              {"parameters",
               {{{"name", "a"}, {"unit", "1"}, {"bounds", {0.1, 0.9}}, {"keys", {{{"experiment", "twin"}, {"key", "params.a"}}}}},
                {{"name", "b"}, {"unit", "1"}, {"bounds", {1.0, 5.0}}, {"keys", {{{"experiment", "twin"}, {"key", "params.b"}}}}},
                {{"name", "c"}, {"unit", "1"}, {"bounds", {0.5, 2.0}}, {"log_scale", true},
                 {"keys", {{{"experiment", "twin"}, {"key", "params.c"}}}}}}},
              {"targets", targets},
              {"budget", 40},
              {"seed", 3},
              {"batch_size", 2}};
}

JobSpecOptions analytic() { return JobSpecOptions{false}; }

std::string error_field(const json& job) {
  try {
    parse_job_spec(job, ".", analytic());
  } catch (const ConfigError& e) {
    return e.field();
  }
  return "(no error)";
}

}  // namespace

TEST_CASE("calibration recovers the parameters of a noisy analytic twin within its standard errors", "[calibration]") {
  const double a = 0.62, b = 2.4, c = 1.3;
  JobSpec spec = parse_job_spec(twin_job(a, b, c, 0.2), ".", analytic());
  AnalyticEvaluator ev(twin_result, 0.02);
  CalibrationResult r = calibrate(spec, ev);
  const double truth[3] = {a, b, c};
  for (int k = 0; k < 3; ++k) {
    const auto& p = r.parameters[static_cast<size_t>(k)];
    INFO(p.name << " = " << p.value << " +- " << p.stderr_ << " (true " << truth[k] << "), stop " << r.stop_reason
                << ", evaluations " << ev.calls << ", misfit " << r.misfit);
    CHECK(std::abs(p.value - truth[k]) <= 2.0 * p.stderr_);
    CHECK(p.stderr_ < 0.1 * (p.upper - p.lower));  // the estimate means something
  }
  WARN("twin: " << ev.calls << " evaluations, stop " << r.stop_reason << ", misfit " << r.misfit << ", a=" << r.parameters[0].value
                << "+-" << r.parameters[0].stderr_ << " b=" << r.parameters[1].value << "+-" << r.parameters[1].stderr_
                << " c=" << r.parameters[2].value << "+-" << r.parameters[2].stderr_);
  CHECK(ev.calls <= 40);
  CHECK(r.misfit <= r.misfit_threshold * 2.0);
  CHECK_FALSE(r.ridge.present);
  for (const auto& p : r.parameters) CHECK(p.determined);
  CHECK(r.evaluations_simulated == ev.calls);
  // The check evaluation is reported beside the surrogate.
  CHECK(r.check_evaluation.contains("twin"));
  for (const auto& t : r.residuals) CHECK(std::abs(t.simulated - t.surrogate) < 3.0 * t.sigma);
}

TEST_CASE("result.json says whether the DEM check lands within the threshold and which target is furthest off",
          "[calibration]") {
  CalibrationResult r;
  r.misfit_threshold = 8.57;
  r.misfit_history = {20.5, 0.09, 31.9};
  TargetResidual h, cof;
  h.name = "repose h/r";
  h.residual = 0.57;
  cof.name = "steady cof";
  cof.residual = -4.14;
  r.residuals = {h, cof};
  r.misfit = 17.4;  // the loop converged on its best point (0.09), the check at the moved optimum did not
  json c = to_json(r)["check"];
  CHECK_FALSE(c["within_threshold"].get<bool>());
  CHECK(c["best_loop_misfit"].get<double>() == 0.09);
  CHECK(c["largest_residual"]["target"] == "steady cof");
  CHECK(c["largest_residual"]["normalised_residual"].get<double>() == -4.14);
  r.misfit = 6.9;
  CHECK(to_json(r)["check"]["within_threshold"].get<bool>());
  r.misfit = NAN;  // a failed check is never "within"
  CHECK_FALSE(to_json(r)["check"]["within_threshold"].get<bool>());
}

TEST_CASE("the loop never requests the same config twice, with batches and noise seeds", "[calibration]") {
  json job = twin_job(0.3, 4.0, 0.8, 0.2);
  job["batch_size"] = 3;
  job["noise_seeds"] = 2;
  job["budget"] = 30;
  JobSpec spec = parse_job_spec(job, ".", analytic());
  AnalyticEvaluator ev(twin_result, 0.05);
  CalibrationResult r = calibrate(spec, ev);
  int max_requests = 0;
  for (const auto& [cfg, n] : ev.requests) max_requests = std::max(max_requests, n);
  CHECK(max_requests == 1);
  CHECK(ev.calls <= 30);
  CHECK(static_cast<int>(ev.requests.size()) == ev.calls);
  // The measured noise floor (sd 0.05) enters the residual report.
  for (const auto& t : r.residuals) {
    CHECK(t.noise_sd > 0.005);
    CHECK(t.noise_sd < 0.25);
  }
}

TEST_CASE("linear parameter solved in closed form", "[calibration][linear]") {
  SECTION("weighted least squares on noise-free linear data") {
    Eigen::VectorXd f(3), s(3), t(3);
    f << 2.0e-9, 5.0e-9, 1.0e-9;  // fields at k0
    s << 1e-10, 3e-10, 2e-10;
    const double k0 = 1e-4, k = 3.7e-4;
    t = f * (k / k0);
    LinearSolution sol = solve_linear_parameter(f, t, s, k0, 1e-6, 1e-2);
    CHECK(std::abs(sol.value - k) / k < 1e-9);
    CHECK_FALSE(sol.clipped);
    LinearSolution clipped = solve_linear_parameter(f, t, s, k0, 1e-6, 2e-4);
    CHECK(clipped.clipped);
    CHECK(clipped.value == 2e-4);
  }
  SECTION("a job whose only parameter is linear: one evaluation, exact k") {
    const double W = 3.2, H = 2.0e9, k_true = 4.2e-4;  // wear volume = k W / H (Archard)
    auto model = [=](const json& p) {
      double k = p.at("k");
      return json{{"shear_work_J", W}, {"wear_volume_m3", k * W / H}, {"mass_change_g", -k * W / H * 2.9e6}};
    };
    json job = {{"name", "wear"}, {"simulant", "analytic"},
                {"experiments", {{"pod", {{"experiment", "pod"}, {"params", {{"k", 1e-4}}}}}}},
                {"parameters", {{{"name", "k"}, {"unit", "1"}, {"bounds", {1e-6, 1e-2}}, {"solve", "linear"},
                                 {"keys", {{{"experiment", "pod"}, {"key", "params.k"}}}}}}},
                {"targets", {{{"name", "volume"}, {"experiment", "pod"}, {"field", "wear_volume_m3"}, {"value", k_true * W / H},
                              {"sigma", 1e-14}, {"unit", "m3"}, {"depends_linearly_on", "k"}},
                             {{"name", "mass"}, {"experiment", "pod"}, {"field", "mass_change_g"}, {"value", -k_true * W / H * 2.9e6},
                              {"sigma", 1e-7}, {"unit", "g"}, {"depends_linearly_on", "k"}}}}};
    JobSpec spec = parse_job_spec(job, ".", analytic());
    CHECK(spec.parameters[0].reference == 1e-4);
    AnalyticEvaluator ev(model, 0.0);
    CalibrationResult r = calibrate(spec, ev);
    CHECK(ev.calls == 1);
    CHECK(std::abs(r.parameters[0].value - k_true) / k_true < 1e-9);
    CHECK(r.misfit < 1e-12);
  }
  SECTION("searched friction plus linear wear coefficient") {
    // Shear work depends on the friction mu; wear = k * shear work / H.
    auto model = [](const json& p) {
      double mu = p.at("mu"), k = p.at("k");
      double work = 5.0 * mu + 2.0 * mu * mu;
      return json{{"cof", mu * (1.0 - 0.2 * mu)}, {"shear_work_J", work}, {"wear_volume_m3", k * work * 1e-9}};
    };
    const double mu = 0.45, k = 2.5e-3;
    json truth = model({{"mu", mu}, {"k", k}});
    json job = {{"name", "pod"}, {"simulant", "analytic"},
                {"experiments", {{"pod", {{"experiment", "pod"}, {"params", {{"mu", 0.3}, {"k", 1e-3}}}}}}},
                {"parameters", {{{"name", "mu"}, {"unit", "1"}, {"bounds", {0.1, 0.9}}, {"keys", {{{"experiment", "pod"}, {"key", "params.mu"}}}}},
                                {{"name", "k"}, {"unit", "1"}, {"bounds", {1e-5, 1e-1}}, {"solve", "linear"},
                                 {"keys", {{{"experiment", "pod"}, {"key", "params.k"}}}}}}},
                {"targets", {{{"name", "cof"}, {"experiment", "pod"}, {"field", "cof"}, {"value", truth["cof"]}, {"sigma", 0.01}, {"unit", "1"}},
                             {{"name", "wear"}, {"experiment", "pod"}, {"field", "wear_volume_m3"}, {"value", truth["wear_volume_m3"]},
                              {"sigma", 1e-12}, {"unit", "m3"}, {"depends_linearly_on", "k"}}}},
                {"budget", 20}};
    JobSpec spec = parse_job_spec(job, ".", analytic());
    AnalyticEvaluator ev(model, 0.0);
    CalibrationResult r = calibrate(spec, ev);
    INFO("mu " << r.parameters[0].value << " +- " << r.parameters[0].stderr_ << ", k " << r.parameters[1].value << " +- "
               << r.parameters[1].stderr_ << ", stop " << r.stop_reason << ", calls " << ev.calls);
    CHECK(std::abs(r.parameters[0].value - mu) <= std::max(2.0 * r.parameters[0].stderr_, 1e-3));
    CHECK(std::abs(r.parameters[1].value - k) <= std::max(2.0 * r.parameters[1].stderr_, 1e-3 * k));
    CHECK(ev.calls <= 20);
  }
}

TEST_CASE("a ridge y = f(a + b) is reported with its direction and a breaking target", "[calibration][ridge]") {
  auto model = [](const json& p) {
    double a = p.at("a"), b = p.at("b");
    double s = a + b;
    return json{{"angle_deg", 20.0 + 15.0 * s + 3.0 * s * s}, {"flow_s", 4.0 + 2.0 * std::sqrt(s)}, {"cof", 0.2 + 0.5 * a}};
  };
  json truth = model({{"a", 0.3}, {"b", 0.4}});
  json job = {{"name", "ridge"}, {"simulant", "analytic"},
              {"experiments", {{"repose", {{"experiment", "analytic_heap"}, {"params", {{"a", 0.5}, {"b", 0.5}}}}}}},
              {"parameters", {{{"name", "a"}, {"unit", "1"}, {"bounds", {0.0, 1.0}}, {"keys", {{{"experiment", "repose"}, {"key", "params.a"}}}}},
                              {{"name", "b"}, {"unit", "1"}, {"bounds", {0.0, 1.0}}, {"keys", {{{"experiment", "repose"}, {"key", "params.b"}}}}}}},
              {"targets", {{{"name", "angle"}, {"experiment", "repose"}, {"field", "angle_deg"}, {"value", truth["angle_deg"]},
                            {"sigma", 0.5}, {"unit", "deg"}},
                           {{"name", "flow"}, {"experiment", "repose"}, {"field", "flow_s"}, {"value", truth["flow_s"]}, {"sigma", 0.05}, {"unit", "s"}}}},
              {"budget", 20}};
  JobSpec spec = parse_job_spec(job, ".", analytic());
  AnalyticEvaluator ev(model, 0.0);
  CalibrationResult r = calibrate(spec, ev);
  INFO("condition " << r.ridge.condition_number << ", max |rho| " << r.ridge.max_abs_correlation << ": " << r.ridge.breaker);
  REQUIRE(r.ridge.present);
  CHECK(r.ridge.parameters.size() == 2);
  // Direction (1, -1)/sqrt2 in range-scaled coordinates (both ranges are 1).
  REQUIRE(r.ridge.direction.size() == 2);
  CHECK(std::abs(r.ridge.direction[0]) == Approx(std::sqrt(0.5)).margin(0.05));
  CHECK(r.ridge.direction[0] * r.ridge.direction[1] < 0.0);
  CHECK((r.ridge.condition_number > 1e5 || r.ridge.max_abs_correlation > 0.95));
  CHECK(r.ridge.breaker.find("'cof'") != std::string::npos);
  // Along the ridge the sum is still determined; neither parameter is.
  CHECK(r.parameters[0].value + r.parameters[1].value == Approx(0.7).margin(0.01));
  CHECK_FALSE(r.parameters[0].determined);
  CHECK_FALSE(r.parameters[1].determined);
}

TEST_CASE("the final fit stays within 0.15 of each range of the loop's best DEM point and says when it stops there",
          "[calibration]") {
  // A steep line the loop samples coarsely (budget 4: three points and the check; sigma 0.01, so
  // no convergence): the surrogate interpolates between its points towards the truth a = 0.70,
  // which lies further than 0.15 from the best of them for this seed, so the fit stops at the trust
  // region's edge.
  const double truth = 0.70;
  auto model = [](const json& p) { return json{{"y", 10.0 * p.at("a").get<double>()}}; };
  json job = {{"name", "trust"}, {"simulant", "analytic"},
              {"experiments", {{"e", {{"experiment", "analytic"}, {"params", {{"a", 0.5}}}}}}},
              {"parameters", {{{"name", "a"}, {"unit", "1"}, {"bounds", {0.0, 1.0}}, {"keys", {{{"experiment", "e"}, {"key", "params.a"}}}}}}},
              {"targets", {{{"name", "y"}, {"experiment", "e"}, {"field", "y"}, {"value", 10.0 * truth}, {"sigma", 0.01}, {"unit", "1"}}}},
              {"budget", 4}, {"batch_size", 1}, {"probe_undetermined", false}};
  JobSpec spec = parse_job_spec(job, ".", analytic());
  AnalyticEvaluator ev(model, 0.0);
  const CalibrationResult r = calibrate(spec, ev);
  REQUIRE(r.points.rows() == 3);
  Eigen::Index best = 0;
  for (Eigen::Index i = 1; i < 3; ++i) {
    if (r.misfit_history[static_cast<size_t>(i)] < r.misfit_history[static_cast<size_t>(best)]) best = i;
  }
  const double incumbent = r.points(best, 0), estimate = r.parameters[0].value;
  INFO("loop points " << r.points.transpose() << "; best " << incumbent << ", estimate " << estimate);
  REQUIRE(std::abs(truth - incumbent) > 0.15);  // the case this test is about
  CHECK(estimate == Approx(incumbent + (truth > incumbent ? 0.15 : -0.15)).margin(1e-6));
  CHECK(r.parameters[0].at_trust_bound);
  CHECK_FALSE(r.parameters[0].at_bound);
}

TEST_CASE("job-spec validation names the offending field", "[jobspec]") {
  json good = twin_job(0.5, 3.0, 1.0, 0.2);
  CHECK(error_field(good) == "(no error)");
  json j = good;
  j["budgett"] = 3;
  CHECK(error_field(j) == "budgett");
  j = good;
  j["parameters"][1]["bounds"] = {2.0, 2.0};
  CHECK(error_field(j) == "parameters[1].bounds");
  j = good;
  j["parameters"][0]["bounds"] = {0.9, 0.1};
  CHECK(error_field(j) == "parameters[0].bounds");
  j = good;
  j["targets"][2]["sigma"] = 0.0;
  CHECK(error_field(j) == "targets[2].sigma");
  j = good;
  j["targets"][2]["sigma"] = -1.0;
  CHECK(error_field(j) == "targets[2].sigma");
  j = good;
  j["targets"][0]["experiment"] = "drum";
  CHECK(error_field(j) == "targets[0].experiment");
  j = good;
  j["parameters"][2]["keys"][0]["key"] = "params.nope";
  CHECK(error_field(j) == "parameters[2].keys[0].key");
  j = good;
  j["parameters"][0]["colour"] = "red";
  CHECK(error_field(j) == "parameters[0].colour");
  j = good;
  j["targets"][0]["depends_linearly_on"] = "a";  // a is searched, not linear
  CHECK(error_field(j) == "targets[0].depends_linearly_on");
  j = good;
  j["noise_seeds"] = 2;
  j["noise_seed_key"] = "rng.seed";
  CHECK(error_field(j) == "noise_seed_key");
  // With the engine's registry required, an experiment it does not know is named.
  try {
    parse_job_spec(good, ".");
    FAIL("an unknown engine experiment was accepted");
  } catch (const ConfigError& e) {
    CHECK(e.field() == "experiments.twin.experiment");
  }
  // A result field that does not exist is reported at the first evaluation, naming the target.
  j = good;
  j["targets"][3]["field"] = "angles_deg.h_over_r";
  JobSpec spec = parse_job_spec(j, ".", analytic());
  AnalyticEvaluator ev(twin_result, 0.0);
  try {
    calibrate(spec, ev);
    FAIL("a missing result field was accepted");
  } catch (const ConfigError& e) {
    CHECK(e.field() == "targets[3].field");
    CHECK(std::string(e.what()).find("angles_deg.h_over_r") != std::string::npos);
    CHECK(ev.calls <= 7);  // the start design of max(2d+1, 5) points
  }
}

TEST_CASE("baselines run on the same evaluator and misfit", "[baselines]") {
  JobSpec spec = parse_job_spec(twin_job(0.62, 2.4, 1.3, 0.2), ".", analytic());
  AnalyticEvaluator ev1(twin_result, 0.0), ev2(twin_result, 0.0);
  BaselineResult lhs = run_lhs_best_of_n(spec, ev1, 12, 4.0);
  CHECK(lhs.evaluations == 12);
  CHECK(ev1.calls == 12);
  CHECK(lhs.best_misfit == Approx(*std::min_element(lhs.misfit_history.begin(), lhs.misfit_history.end())));
  BaselineResult bob = run_direct_bobyqa(spec, ev2, 60, 4.0);
  CHECK(bob.evaluations <= 60);
  // Smooth noise-free problem: BOBYQA reaches the misfit threshold.
  CHECK(bob.best_misfit <= 4.0);
  CHECK(bob.evaluations_to_threshold > 0);
}

TEST_CASE("a baseline's answer is judged with the calibration's posterior errors", "[baselines]") {
  // One searched parameter, one target: y1 = 10 a + 2 b + c = 10 a + 7 at the config's b, c, sigma
  // 0.2, no noise. The posterior of a is then normal with sd sigma / 10 = 0.02 around the target's
  // a = 0.62 (far from the bounds 0.1, 0.9), and E[chi^2] at the truth is 1 (one target, no floor).
  json job = twin_job(0.62, 3.0, 1.0, 0.2);
  job["parameters"] = json::array({job["parameters"][0]});
  job["targets"] = json::array({job["targets"][0]});
  JobSpec spec = parse_job_spec(job, ".", analytic());
  AnalyticEvaluator ev(twin_result, 0.0);
  BaselineResult lhs = run_lhs_best_of_n(spec, ev, 10, -std::numeric_limits<double>::infinity());
  REQUIRE(lhs.points.rows() == 10);
  REQUIRE(lhs.outputs.cols() == 1);
  CHECK(lhs.evaluations_at == std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10});
  CHECK(std::isnan(lhs.noise_variance(0, 0)));  // single-seed runs measure no noise
  const BaselineEstimate e = baseline_estimate(spec, lhs, 10);
  REQUIRE(e.estimate.parameters.size() == 1);
  const ParameterEstimate& a = e.estimate.parameters[0];
  CHECK(a.stderr_ == Approx(0.02).epsilon(0.1));
  CHECK(a.determined);  // 0.02 of a range of 0.8
  CHECK(e.estimate.misfit_threshold == Approx(1.0));
  CHECK(e.misfit == Approx(*std::min_element(lhs.point_misfit.begin(), lhs.point_misfit.end())));
  CHECK(e.evaluations == 10);
  // Its value is the best point's, not a fit: within one LHS cell (0.08) of 0.62.
  CHECK(std::abs(a.value - 0.62) < 0.08);
  // After 4 points the answer is the best of those 4 and the GP has less to go on.
  const BaselineEstimate e4 = baseline_estimate(spec, lhs, 4);
  CHECK(e4.evaluations == 4);
  CHECK(e4.misfit >= e.misfit);
  CHECK_THROWS_AS(baseline_estimate(spec, lhs, 1), std::invalid_argument);
  CHECK_THROWS_AS(baseline_estimate(spec, lhs, 11), std::invalid_argument);
}

namespace {

// The twin, with every run at a < 0.25 ending in a blow-up that survived the evaluator's retries.
class BlowingUpEvaluator final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext&) override {
    ++calls;
    if (config.at("params").at("a").get<double>() < 0.25) throw BlowUpError("speed 61 m/s exceeds max_speed_m_s = 50 (test)");
    return Evaluation{twin_result(config.at("params")), false, ""};
  }
  int calls = 0;
};

// The twin as an S-seed replicate result: the means at the usual paths, `seed_sd` beside them and
// the replicates record (engine/evaluator/replicates.hpp).
class ReplicateEvaluator final : public Evaluator {
 public:
  explicit ReplicateEvaluator(int seeds) : seeds_(seeds) {}
  Evaluation evaluate(const json& config, const RunContext&) override {
    seeds_seen.push_back(config.at("seed").get<long>());
    json r = twin_result(config.at("params"));
    r["seed_sd"] = {{"y1", 0.2}, {"y2", 0.4}, {"y3", 0.2}, {"y4", 0.2}};
    r["replicates"] = {{"count", seeds_}};
    return Evaluation{r, false, ""};
  }
  std::vector<long> seeds_seen;

 private:
  int seeds_;
};

}  // namespace

TEST_CASE("a run that fails fails its point, not the job: recorded, left out, the job goes on", "[calibration][failure]") {
  JobSpec spec = parse_job_spec(twin_job(0.62, 2.4, 1.3, 0.2), ".", analytic());
  BlowingUpEvaluator ev;
  CalibrationResult r = calibrate(spec, ev);
  REQUIRE(r.evaluations_failed >= 1);
  REQUIRE(r.failures.size() == static_cast<size_t>(r.evaluations_failed));
  const json& f = r.failures.front();
  CHECK(f["experiment"] == "twin");
  CHECK(f["parameters"]["a"].get<double>() < 0.25);
  CHECK(f["message"].get<std::string>().find("max_speed_m_s") != std::string::npos);
  CHECK(f["stage"] == "design");
  // The fit goes on over the rest and still finds the twin's parameters.
  CHECK(r.parameters[0].value == Approx(0.62).margin(0.05));
  CHECK(std::isfinite(r.misfit));
  CHECK(r.evaluations_simulated + r.evaluations_failed + r.evaluations_cached <= spec.budget);
  json j = to_json(r);
  CHECK(j["evaluations_failed"] == r.evaluations_failed);
  CHECK(j["failures"].size() == r.failures.size());
}

TEST_CASE("a target field missing from the result names the experiment, the field and the fields there are", "[calibration]") {
  json job = twin_job(0.62, 2.4, 1.3, 0.2);
  job["targets"][1]["field"] = "angles_deg.bottom";
  JobSpec spec = parse_job_spec(job, ".", analytic());
  AnalyticEvaluator ev(twin_result, 0.0);
  try {
    calibrate(spec, ev);
    FAIL("no error");
  } catch (const ConfigError& e) {
    CHECK(e.field() == "targets[1].field");
    const std::string msg = e.what();
    CHECK(msg.find("experiment 'twin'") != std::string::npos);
    CHECK(msg.find("'angles_deg.bottom'") != std::string::npos);
    CHECK(msg.find("y1, y2, y3, y4") != std::string::npos);
  }
}

TEST_CASE("replicate results give the noise floor: seed_sd^2 / S per target, no noise seeds run", "[calibration][noise]") {
  json job = twin_job(0.62, 2.4, 1.3, 0.2);
  job["noise_seeds"] = 2;  // asked for, but the replicates already measure the floor
  job["budget"] = 16;
  JobSpec spec = parse_job_spec(job, ".", analytic());
  ReplicateEvaluator ev(4);
  CalibrationResult r = calibrate(spec, ev);
  CHECK(r.noise_source == "replicates");
  // Every run at the job's own seed: no noise replicate was requested.
  for (long s : ev.seeds_seen) CHECK(s == 1);
  REQUIRE(r.residuals.size() == 4);
  CHECK(r.residuals[0].noise_sd == Approx(0.2 / 2.0).epsilon(1e-9));
  CHECK(r.residuals[1].noise_sd == Approx(0.4 / 2.0).epsilon(1e-9));
  CHECK(to_json(r)["noise_source"] == "replicates");
}

TEST_CASE("batch size defaults to the job's threads; the progress shows the evaluations in flight", "[calibration][batch]") {
  json job = twin_job(0.62, 2.4, 1.3, 0.2);
  job.erase("batch_size");
  job["budget"] = 16;
  JobSpec spec = parse_job_spec(job, ".", analytic());
  CHECK(spec.batch_size == 0);
  AnalyticEvaluator ev(twin_result, 0.0);
  CalibrationOptions options;
  options.threads = 3;
  std::map<std::string, int> most_in_flight;
  options.progress = [&](const CalibrationProgress& p) { most_in_flight[p.stage] = std::max(most_in_flight[p.stage], p.in_flight); };
  CalibrationResult r = calibrate(spec, ev, options);
  CHECK(r.batch_size == 3);
  CHECK(to_json(r)["batch_size"] == 3);
  CHECK(most_in_flight["design"] == 7);  // the start design: max(2d + 1, 5) points of one experiment
  CHECK(most_in_flight["search"] == 3);
  CHECK(most_in_flight["done"] == 0);
  // A replicate config counts its seeds: 3 points x 4 seeds in flight.
  job["experiments"]["twin"]["replicates"] = {{"count", 4}};
  AnalyticEvaluator ev4(twin_result, 0.0);
  most_in_flight.clear();
  calibrate(parse_job_spec(job, ".", analytic()), ev4, options);
  CHECK(most_in_flight["search"] == 12);
  json bad = job;
  bad["batch_size"] = 0;
  CHECK(error_field(bad) == "batch_size");
}

TEST_CASE("a parameter is determined when its stderr is within 15 % of its range, 20 % of a linear one's value", "[calibration]") {
  ParameterEstimate mu{.name = "sliding_friction", .unit = "1", .value = 0.5, .stderr_ = 0.1, .lower = 0.2, .upper = 0.998};
  CHECK(parameter_determined(mu));  // 0.1 <= 0.15 x 0.798 = 0.12
  mu.stderr_ = 0.13;
  CHECK_FALSE(parameter_determined(mu));
  mu.stderr_ = 884.0;  // the main command's friction of engine 0.4.0 (a ridge)
  CHECK_FALSE(parameter_determined(mu));
  mu.stderr_ = NAN;
  CHECK_FALSE(parameter_determined(mu));
  // Log scale: stderr / value against 15 % of ln(upper / lower) = 0.15 ln 10 = 0.345.
  ParameterEstimate gamma{.name = "surface_energy_J_m2", .unit = "J/m^2", .value = 0.02, .stderr_ = 0.0068, .lower = 0.0045, .upper = 0.045,
                          .log_scale = true};
  CHECK(parameter_determined(gamma));  // 0.34
  gamma.stderr_ = 0.0071;              // 0.355
  CHECK_FALSE(parameter_determined(gamma));
  // Linear (closed form over four decades): within 20 % of the value.
  ParameterEstimate k{.name = "wear_coefficient_m3_J", .unit = "m^3/J", .value = 6.5e-11, .stderr_ = 1.2e-11, .lower = 1e-13, .upper = 1e-9,
                      .linear = true};
  CHECK(parameter_determined(k));
  k.stderr_ = 2.7e-11;  // the main command's k of engine 0.4.0: 42 %
  CHECK_FALSE(parameter_determined(k));
  // result.json lists what is not determined.
  CalibrationResult r;
  k.determined = parameter_determined(k);
  mu.determined = false;
  gamma.determined = true;
  r.parameters = {mu, gamma, k};
  json j = to_json(r);
  CHECK(j["undetermined_parameters"] == json::array({"sliding_friction", "wear_coefficient_m3_J"}));
  CHECK(j["parameters"]["surface_energy_J_m2"]["determined"].get<bool>());
}

TEST_CASE("an undetermined parameter says what its main target would need: a tighter lab sigma or more seeds", "[calibration]") {
  // k of the session-15 main command: 5.2e-11 +- 2.0e-11 (39 %) against the rule's 20 %, all of its
  // information from R15 -> R30 (sigma 0.005 g; seed noise 4e-5 g): the lab's sigma must shrink
  // by 2.0e-11 / (0.2 x 5.2e-11) = 1.92x, to 0.0026 g.
  ParameterEstimate k{.name = "wear_coefficient_m3_J", .unit = "m^3/J", .value = 5.2e-11, .stderr_ = 2.0e-11, .lower = 1e-13, .upper = 1e-9,
                      .linear = true};
  const std::vector<TargetInformation> pin = {{"R15 -> R30", 1.0, 0.005, 4e-5}, {"cof", 0.0, 0.03, 0.02}};
  const std::string why_k = what_would_determine(k, pin);
  INFO(why_k);
  CHECK_THAT(why_k, Catch::Contains("shrink 1.9x") && Catch::Contains("100 % of what is known about it comes from 'R15 -> R30'") &&
                        Catch::Contains("a lab reading with sigma <= 0.0026"));
  // A friction whose main target is dominated by the DEM's seed noise (2.5 deg against the lab's
  // 1.41): 0.24 +- 0.18 on 0.2-0.998 must shrink 0.18 / 0.1197 = 1.50x, the h/r's sqrt(1.41^2 +
  // 2.5^2) = 2.87 to 1.91 deg, so its seed noise to sqrt(1.91^2 - 1.41^2) = 1.29: (2.5 / 1.29)^2 =
  // 3.8x the seeds.
  ParameterEstimate mu{.name = "sliding_friction", .unit = "1", .value = 0.24, .stderr_ = 0.18, .lower = 0.2, .upper = 0.998};
  const std::vector<TargetInformation> heap = {{"bottom", 0.3, 4.0, 1.5}, {"h/r", 0.7, 1.41, 2.5}};
  const std::string why_mu = what_would_determine(mu, heap);
  INFO(why_mu);
  CHECK_THAT(why_mu, Catch::Contains("'h/r'") && Catch::Contains("3.8x the seeds"));
  // Where the seed noise alone exceeds what is needed, both are named.
  mu.stderr_ = 0.6;
  CHECK_THAT(what_would_determine(mu, heap), Catch::Contains("and more seeds"));
  // A determined parameter needs nothing.
  mu.determined = true;
  CHECK(what_would_determine(mu, heap).empty());
}

namespace {

// Two experiments of a twin: a "heap" with a coarse (cheap) resolution that reads y1 2 higher and
// y2 10 % lower than the fine one, and a "pin" that has only one resolution. Counts what it runs.
class TwoFidelityEvaluator final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext&) override {
    const json& p = config.at("params");
    json full = twin_result(p);
    const bool coarse = config.value("resolution", "fine") == "coarse";
    ++runs[config.at("experiment").get<std::string>() + (coarse ? " coarse" : " fine")];
    if (config.at("experiment") == "pin") return Evaluation{json{{"y3", full["y3"]}}, false, ""};
    double y1 = full["y1"], y2 = full["y2"];
    if (coarse) y1 += 2.0, y2 *= 0.9;
    return Evaluation{json{{"y1", y1}, {"y2", y2}}, false, ""};
  }
  std::map<std::string, int> runs;
};

json two_fidelity_job(double a, double b, double c) {
  json truth = twin_result({{"a", a}, {"b", b}, {"c", c}});
  json params = {{"a", 0.5}, {"b", 3.0}, {"c", 1.0}};
  auto keys = [](const char* k) {
    return json::array({{{"experiment", "heap"}, {"key", std::string("params.") + k}}, {{"experiment", "pin"}, {"key", std::string("params.") + k}}});
  };
  return json{{"name", "two-fidelity twin"},
              {"simulant", "analytic"},
              {"experiments",
               {{"heap", {{"experiment", "heap"}, {"seed", 1}, {"resolution", "fine"}, {"params", params}}},
                {"pin", {{"experiment", "pin"}, {"seed", 1}, {"params", params}}}}},
              {"parameters",
               {{{"name", "a"}, {"unit", "1"}, {"bounds", {0.1, 0.9}}, {"keys", keys("a")}},
                {{"name", "b"}, {"unit", "1"}, {"bounds", {1.0, 5.0}}, {"keys", keys("b")}},
                {{"name", "c"}, {"unit", "1"}, {"bounds", {0.5, 2.0}}, {"log_scale", true}, {"keys", keys("c")}}}},
              {"targets",
               {{{"name", "y1"}, {"experiment", "heap"}, {"field", "y1"}, {"value", truth["y1"]}, {"sigma", 0.2}, {"unit", "deg"}},
                {{"name", "y2"}, {"experiment", "heap"}, {"field", "y2"}, {"value", truth["y2"]}, {"sigma", 0.2}, {"unit", "deg"}},
                {{"name", "y3"}, {"experiment", "pin"}, {"field", "y3"}, {"value", truth["y3"]}, {"sigma", 0.2}, {"unit", "1"}}}},
              {"cheap_fidelity", {{"relative_cost", 0.2}, {"experiments", {{"heap", {{"resolution", "coarse"}}}}}}},
              {"budget", 40},
              {"seed", 3},
              {"batch_size", 2}};
}

}  // namespace

TEST_CASE("a job with a cheap fidelity: co-kriged targets, rho and delta reported, the optimum checked at the expensive one",
          "[calibration][multifidelity]") {
  const double a = 0.62, b = 2.4, c = 1.3;
  JobSpec spec = parse_job_spec(two_fidelity_job(a, b, c), ".", analytic());
  REQUIRE(spec.cheap_fidelity.enabled());
  TwoFidelityEvaluator ev;
  CalibrationResult r = calibrate(spec, ev);
  const double truth[3] = {a, b, c};
  INFO("stop " << r.stop_reason << ", misfit " << r.misfit << ", fidelities " << r.fidelities.dump() << ", heap fine " << ev.runs["heap fine"]
               << ", heap coarse " << ev.runs["heap coarse"] << ", pin " << ev.runs["pin fine"]);
  for (int k = 0; k < 3; ++k) {
    const auto& p = r.parameters[static_cast<size_t>(k)];
    INFO(p.name << " = " << p.value << " +- " << p.stderr_ << " (true " << truth[k] << ")");
    CHECK(std::abs(p.value - truth[k]) <= 2.0 * p.stderr_ + 1e-3 * (p.upper - p.lower));
  }
  CHECK(r.misfit <= r.misfit_threshold);
  // The cheap fidelity ran the heap only, never the pin.
  CHECK(ev.runs["heap coarse"] > 0);
  CHECK(ev.runs.count("pin coarse") == 0);
  CHECK(ev.runs["pin fine"] == ev.runs["heap fine"]);
  REQUIRE(r.fidelities.is_object());
  CHECK(r.fidelities["cheap"]["points"] == ev.runs["heap coarse"]);
  CHECK(r.fidelities["expensive"]["points"].get<int>() + 1 >= ev.runs["heap fine"]);  // + the check point
  CHECK(r.fidelities["cost_spent_points"].get<double>() <= 19.0 + 1e-9);  // (40 - 2 for the check) / 2 experiments
  // Expensive = rho cheap + delta: y1 = cheap - 2 (rho 1, delta -2), y2 = cheap / 0.9 (rho 1.11, delta 0).
  const json& t = r.fidelities["targets"];
  REQUIRE(t.size() == 3);
  CHECK(t[0]["cokriged"] == true);
  CHECK(t[0]["rho"].get<double>() == Approx(1.0).margin(0.1));
  CHECK(t[0]["delta_at_optimum"].get<double>() == Approx(-2.0).margin(0.4));
  CHECK(t[1]["rho"].get<double>() == Approx(1.0 / 0.9).margin(0.1));
  CHECK(t[2]["cokriged"] == false);
  // The result JSON carries the report.
  CHECK(to_json(r)["fidelities"]["targets"][0]["rho"] == t[0]["rho"]);
}

TEST_CASE("job-spec validation of a cheap fidelity names the field", "[jobspec][multifidelity]") {
  json job = two_fidelity_job(0.62, 2.4, 1.3);
  job["cheap_fidelity"]["relative_cost"] = 1.0;
  CHECK(error_field(job) == "cheap_fidelity.relative_cost");
  job = two_fidelity_job(0.62, 2.4, 1.3);
  job["cheap_fidelity"]["experiments"] = {{"nope", {{"resolution", "coarse"}}}};
  CHECK(error_field(job) == "cheap_fidelity.experiments.nope");
  job = two_fidelity_job(0.62, 2.4, 1.3);
  job["cheap_fidelity"]["experiments"] = json::object();
  CHECK(error_field(job) == "cheap_fidelity.experiments");
  job = two_fidelity_job(0.62, 2.4, 1.3);
  job["noise_seeds"] = 2;
  CHECK(error_field(job) == "noise_seeds");
  job = two_fidelity_job(0.62, 2.4, 1.3);
  job["cheap_fidelity"]["initial_points"] = 1;
  CHECK(error_field(job) == "cheap_fidelity.initial_points");
}
