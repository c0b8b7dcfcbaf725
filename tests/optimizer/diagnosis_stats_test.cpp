#include <algorithm>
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
  for (const char* name : {"diagnose_lhs1.json", "diagnose_lhs1_quick.json", "diagnose_lms1_quick.json", "diagnose_lhs1_standard.json",
                           "diagnose_lms1_standard.json"}) {
    INFO(name);
    const DiagnosisSpec spec = load_diagnosis_spec(std::string(REGOCAL_SOURCE_DIR) + "/configs/jobs/" + name);
    CHECK(spec.seeds >= 5);  // the gap map's DEM scatter needs at least 5 seeds at the incumbent
  }
}

// A standard diagnosis must differ from its quick one in the heap only: the standard heap
// (experiment config "fidelity": "standard", d 1.0 mm) and the cohesion range Bond-scaled to its
// grains, i.e. the standard calibration job's surface-energy upper bound. Any other difference
// (a target, a sigma, a seed count, the refit method) would make quick and standard verdicts
// incomparable.
TEST_CASE("the standard diagnosis specs are their quick specs on the standard heap", "[diagnosis][jobs]") {
  const std::string dir = std::string(REGOCAL_SOURCE_DIR) + "/configs/jobs/";
  for (const std::string sim : {"lhs1", "lms1"}) {
    INFO(sim);
    const DiagnosisSpec quick = load_diagnosis_spec(dir + "diagnose_" + sim + "_quick.json");
    const DiagnosisSpec standard = load_diagnosis_spec(dir + "diagnose_" + sim + "_standard.json");
    CHECK(quick.job.experiments.at("repose")["fidelity"] == "quick");
    CHECK(standard.job.experiments.at("repose")["fidelity"] == "standard");
    CHECK(standard.job.experiments.at("pin") == quick.job.experiments.at("pin"));
    CHECK(standard.job.fidelity.at("pin") == quick.job.fidelity.at("pin"));
    // The job's fidelity override is what the heap runs with (it replaces the config's defaults).
    const double r_quick = quick.job.fidelity.at("repose")["particles.size_distribution"]["radius_m"];
    const double r_standard = standard.job.fidelity.at("repose")["particles.size_distribution"]["radius_m"];
    CHECK(r_quick == 0.8e-3);
    CHECK(r_standard == 0.5e-3);
    // "Settled" means the same rms speed at both sizes: the thresholds scale with the grain mass.
    const double ke_quick = quick.job.fidelity.at("repose")["rest.kinetic_energy_per_particle_J"];
    const double ke_standard = standard.job.fidelity.at("repose")["rest.kinetic_energy_per_particle_J"];
    CHECK(ke_standard == Approx(ke_quick * std::pow(r_standard / r_quick, 3)).epsilon(1e-12));
    CHECK(standard.job.fidelity.at("repose")["fill.kinetic_energy_per_particle_J"] == ke_standard);
    REQUIRE(standard.job.targets.size() == quick.job.targets.size());
    for (size_t i = 0; i < quick.job.targets.size(); ++i) {
      CHECK(standard.job.targets[i].name == quick.job.targets[i].name);
      CHECK(standard.job.targets[i].value == quick.job.targets[i].value);
      CHECK(standard.job.targets[i].sigma == quick.job.targets[i].sigma);
    }
    CHECK(standard.seeds == quick.seeds);
    CHECK(standard.refits == quick.refits);
    CHECK(standard.max_refits == quick.max_refits);
    CHECK(standard.job.budget == quick.job.budget);
    // Both heaps are monodisperse, so polydispersity (which widens a min and a max radius) acts
    // on the pin slice alone, and the report must say so rather than rank it as the heap's answer.
    for (const DiagnosisSpec* d : {&quick, &standard}) {
      CHECK(d->effect_experiments.at("polydispersity") == std::vector<std::string>{"pin"});
      CHECK(d->effect_experiments.at("rolling_resistance") == std::vector<std::string>{"repose", "pin"});
      CHECK(std::find(d->not_applicable.begin(), d->not_applicable.end(),
                      "polydispersity on repose: its config sets no particles.size_distribution.min_radius_m") != d->not_applicable.end());
    }
    CHECK(standard.holdouts.size() == quick.holdouts.size());
    CHECK(standard.transfers.size() == quick.transfers.size());
    REQUIRE(standard.effects.size() == quick.effects.size());
    const JobSpec calibration = load_job_spec(dir + sim + ".json");
    double gamma_upper = 0.0;
    for (const auto& p : calibration.parameters) if (p.name == "surface_energy_J_m2") gamma_upper = p.upper;
    for (size_t i = 0; i < quick.effects.size(); ++i) {
      INFO(quick.effects[i].name);
      CHECK(standard.effects[i].name == quick.effects[i].name);
      const auto& q = quick.effects[i].parameters[0];
      const auto& s = standard.effects[i].parameters[0];
      if (quick.effects[i].name != "cohesion") {
        CHECK(s.upper == q.upper);
        continue;
      }
      // Bond number kept: gamma / d^2, so x (r_standard / r_quick)^2 from the quick heap's grains.
      CHECK(s.upper == Approx(gamma_upper).epsilon(1e-12));
      CHECK(s.upper == Approx(q.upper * std::pow(r_standard / r_quick, 2)).epsilon(0.03));
    }
  }
}
