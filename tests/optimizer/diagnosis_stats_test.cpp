#include <catch2/catch.hpp>

#include <cmath>

#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/gap_statistics.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/diagnosis/twin.hpp"
#include "optimizer/random.hpp"

using namespace regocal;

TEST_CASE("chi-square tail and normal quantile match tabulated values", "[diagnosis]") {
  CHECK(chi2_survival(3.841459, 1) == Approx(0.05).margin(1e-6));
  CHECK(chi2_survival(18.307038, 10) == Approx(0.05).margin(1e-6));
  CHECK(chi2_survival(124.342, 100) == Approx(0.05).margin(1e-4));
  CHECK(normal_quantile(0.99865) == Approx(3.0).margin(1e-3));
  CHECK(heldout_shrinkage(2.0, 10.0, 2.0) == Approx(1.0));
  CHECK(heldout_shrinkage(6.0, 10.0, 2.0) == Approx(0.5));
}

TEST_CASE("the projected score test finds the missing term of a linear toy model", "[diagnosis]") {
  // y = a + b x + c x^2 is measured; the base model is a + b x (fitted), sigma = 1.
  const int n = 12;
  Eigen::MatrixXd Jt(n, 2), quad(n, 1), step(n, 1), lin(n, 1);
  Eigen::VectorXd y(n);
  SeededRandom rng(5);
  for (int i = 0; i < n; ++i) {
    double x = -1.0 + 2.0 * i / (n - 1);
    Jt(i, 0) = 1.0, Jt(i, 1) = x;
    quad(i, 0) = x * x;
    step(i, 0) = (i % 2 == 0) ? 1.0 : -1.0;  // an alternating term: nearly orthogonal to the truth
    lin(i, 0) = 2.0 * x + 1.0;                // lies in the base model's span: fully absorbed
    y(i) = 1.0 + 0.5 * x + 3.0 * x * x + rng.normal();
  }
  // Residuals of the base least-squares fit, whitened (sigma = 1).
  Eigen::VectorXd theta = Jt.colPivHouseholderQr().solve(y);
  Eigen::VectorXd z = y - Jt * theta;
  ScoreTest tq = projected_score_test(z, Jt, quad);
  ScoreTest ts = projected_score_test(z, Jt, step);
  ScoreTest tl = projected_score_test(z, Jt, lin);
  INFO("T quad " << tq.statistic << " p " << tq.p_value << ", T step " << ts.statistic << ", kappa lin " << tl.absorbed_fraction);
  CHECK(tq.dof == 1);
  CHECK(tq.p_value < 1e-4);
  CHECK(ts.p_value > 0.01);
  CHECK(tl.dof == 0);
  CHECK(tl.absorbed_fraction == Approx(1.0).margin(1e-9));
  CHECK(tq.absorbed_fraction < 0.9);
  // The quadratic term and its own scaled copy are indistinguishable; the alternating one is not.
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(n, n) - column_projector(Jt);
  CHECK(canonical_correlation(P * quad, P * (2.0 * quad)) == Approx(1.0).margin(1e-9));
  CHECK(canonical_correlation(P * quad, P * step) < 0.5);
}

TEST_CASE("the gap map flags a planted bad group and no clean group", "[diagnosis]") {
  json j = twin_diagnosis_spec("none", 0.0, 404);
  for (auto& t : j["job"]["targets"]) {
    if (t["name"] == "poured packing") t["value"] = t["value"].get<double>() + 8.0 * t["sigma"].get<double>();
  }
  j["effects"] = {"embedding"};
  j["max_refits"] = 0;
  DiagnosisSpec spec = parse_diagnosis_spec(j, ".", JobSpecOptions{false});
  ReducedLabEvaluator ev;
  DiagnosisReport r = diagnose(spec, ev);
  for (const auto& g : r.gap_map.groups) {
    INFO("group " << g.name << " chi2 " << g.chi2 << " p " << g.p_value << " threshold " << r.gap_map.group_threshold_p);
    CHECK(g.flagged == (g.name == "packing"));
  }
  CHECK(r.gap_map.misfit);
  CHECK(r.gap_map.entries.size() == 20);
  CHECK(r.gap_map.entries[0].sigma_total >= r.gap_map.entries[0].sigma_measurement);
  // The seed-to-seed scatter of the reduced model is 0.4 deg per angle: 5 seeds estimate it.
  CHECK(r.gap_map.entries[0].seed_sd == Approx(0.4).epsilon(0.8));
}

TEST_CASE("spec errors name the offending field", "[diagnosis]") {
  json j = twin_diagnosis_spec("none", 0.0, 1);
  auto field_of = [](const json& spec) {
    try {
      parse_diagnosis_spec(spec, ".", JobSpecOptions{false});
    } catch (const ConfigError& e) {
      return e.field();
    }
    return std::string("(no error)");
  };
  json a = j;
  a["seeds"] = 3;
  CHECK(field_of(a) == "seeds");
  json b = j;
  b["effects"] = {"rolling_resistance", "angularity"};
  CHECK(field_of(b) == "effects[1]");
  json c = j;
  c["targets"]["mass R2"]["covariates"]["sliding_distance_m"] = "twelve";
  CHECK(field_of(c) == "targets.mass R2.covariates.sliding_distance_m");
  json d = j;
  d["holdouts"] = {{{"name", "h"}, {"fit", {"mass R15"}}, {"predict", {"mass R15"}}}};
  CHECK(field_of(d) == "holdouts[0].predict");
  json e = j;
  e["job"]["targets"][0]["sigma"] = -1;
  CHECK(field_of(e).rfind("job.targets[0]", 0) == 0);
}

TEST_CASE("shipped diagnosis specs parse and their keys exist in the engine's experiments", "[diagnosis][jobs]") {
  for (const char* name : {"diagnose_lhs1.json", "diagnose_lhs1_quick.json", "diagnose_lms1_quick.json"}) {
    INFO(name);
    const DiagnosisSpec spec = load_diagnosis_spec(std::string(REGOCAL_SOURCE_DIR) + "/configs/jobs/" + name);
    CHECK(spec.seeds >= 5);  // the gap map's DEM scatter needs at least 5 seeds at the incumbent
  }
}
