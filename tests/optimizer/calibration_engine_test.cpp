#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "optimizer/baselines.hpp"
#include "optimizer/calibration.hpp"
#include "tests/support/memo_evaluator.hpp"

using namespace regocal;

// Calibration against the real engine (repose + pin_on_disc). The twin's configs are far smaller
// than the shipped quick fidelity so that one point costs a few seconds of one core. They are a
// recovery problem for the optimizer, not a physical model of the lab tests.
//
// Measured (12 Dec, 1 thread, seeds 1-5 at the truth mu 0.7, gamma 0.04 J/m^2; docs/calibration.md):
//  - the first twin's 10 mm tube (~135 grains) gave h/r 9.1, 6.9, 6.4, 0.6, 7.4 deg: not a heap;
//    a 16 mm x 24 mm tube (~590 grains of 2 mm) gives 16.8, 14.8, 15.8 deg (sd ~1 deg), and reacts
//    to both parameters (gamma 0.01: 7.6 deg; mu 0.35: 25.5 deg);
//  - the 220-grain pin slice's shear work per metre scatters by a factor 2-20 between seeds at the
//    same parameters (0.34 / 0.61 J/m over 3 mm; 0.80 / 0.11 / 0.21 over 10 mm; 0.21 / 0.08 / 1.9 with
//    the fit over the last quarter): the pin is still sinking 2.5 mm into the layer while it slides.
//    It cannot carry a friction target at this size, so the twin's pin runs at a fixed friction and
//    carries only the wear coefficient;
//  - a 30 mm x 45 mm tube of 3 mm grains (~1,200) gives 32.55, 32.31 deg (6 s CPU per run), but at
//    that truth friction sits on the saturated end of the repose-friction law and cohesion holds
//    the heap: friction and surface energy lay on a ridge (friction 0.43 +- 0.14 against 0.7).
// Measured 12-13 Dec: the recovery twin now has a dry and a cohesive heap of 4 mm grains in that
// tube (~500 grains, 1.5-2 s each) at the truth mu 0.2, gamma 0.03 J/m^2 (see twin_job).
namespace {

json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  return json::parse(in);
}

std::string source(const std::string& rel) { return std::string(REGOCAL_SOURCE_DIR) + "/" + rel; }

json tiny_repose() {
  json c = read_json(source("configs/experiments/repose_quick.json"));
  apply_override(c, "cylinder.inner_diameter_m", 0.010);
  apply_override(c, "cylinder.height_m", 0.015);
  apply_override(c, "plate.radius_m", 0.03);
  apply_override(c, "lift.speed_m_s", 0.02);
  return c;
}

json tiny_pin() {
  json c = read_json(source("configs/experiments/pin_on_disc_quick.json"));
  apply_override(c, "particles.size_distribution", json{{"kind", "uniform"}, {"min_radius_m", 0.00045}, {"max_radius_m", 0.00055}});
  apply_override(c, "materials.lhs1.youngs_modulus_Pa", 1e8);
  apply_override(c, "settle.max_time_s", 0.06);
  apply_override(c, "settle.kinetic_energy_per_particle_J", 8e-10);  // 1e-10 J x (r / 0.25 mm)^3
  apply_override(c, "pin.dashpot_N_s_m", 10.0);                       // the pin reaches the layer sooner
  apply_override(c, "pin.slice_width_diameters", 3.0);
  apply_override(c, "cell.feed_length_diameters", 8.0);
  apply_override(c, "slide.distance_m", 0.003);
  apply_override(c, "slide.sample_interval_m", 0.00015);
  apply_override(c, "disc.sliding_speed_m_s", 0.2);
  // The mesh wears acceleration x k: 1e3 keeps the slice's geometry change small at k ~ 1e-11.
  apply_override(c, "wear.acceleration_factor", 1e3);
  return c;
}

// A repose heap of the twin: `diameter_m` tube of height 1.5 diameters, grains of `radius_m`
// (monodisperse; KE thresholds scaled by r^3 from 1e-9 J at 1 mm, as the fidelity defaults).
json twin_repose(double diameter_m, double radius_m) {
  json c = read_json(source("configs/experiments/repose_quick.json"));
  apply_override(c, "cylinder.inner_diameter_m", diameter_m);
  apply_override(c, "cylinder.height_m", 1.5 * diameter_m);
  apply_override(c, "plate.radius_m", 2.5 * diameter_m);
  apply_override(c, "lift.speed_m_s", 0.02);
  apply_override(c, "particles.size_distribution", json{{"kind", "monodisperse"}, {"radius_m", radius_m}});
  const double ke = 1e-9 * std::pow(radius_m / 0.001, 3);
  apply_override(c, "fill.kinetic_energy_per_particle_J", ke);
  apply_override(c, "rest.kinetic_energy_per_particle_J", ke);
  return c;
}

// The twin's pin: the tiny slice at sliding friction 0.7 (not searched, see the top of the file),
// its face rigid (wear.deform_mesh false): with a receding face the run at the reference k0 and the
// run at k are different realisations (measured: R30 / k differed by 26 % between k = 1.3e-12 and
// 2e-11 at seed 1); rigid, R30 is exactly k x the simulated shear-work rate (eq. 2.41), which is
// what the linear solve of k assumes.
json twin_pin() {
  json c = tiny_pin();
  apply_override(c, "pairs.lhs1-lhs1.sliding_friction", 0.7);
  apply_override(c, "wear.deform_mesh", false);
  // Half tiny_pin's step: at 0.2 of the Rayleigh step one of three seeds (2000007, a noise seed of
  // the loop) stopped with a grain-grain overlap of 0.5 r under the pin (measured 12 Dec); at 0.1
  // seeds 1, 1000004, 2000007, 3000010, 4000013 all run (4 s CPU each).
  apply_override(c, "time.step_fraction", 0.1);
  return c;
}



// The first twin (10 mm tube, friction shared with the pin): kept for the ridge test below.
json ridge_job(const json& targets_values, int budget, unsigned long seed) {
  const double hr = targets_values.at("h_over_r"), shear = targets_values.at("shear"), r30 = targets_values.at("R30");
  return json{
      {"name", "engine twin: friction, surface energy, wear coefficient"},
      {"simulant", "twin"},
      {"experiments", {{"repose", tiny_repose()}, {"pin", tiny_pin()}}},
      {"parameters",
       {{{"name", "sliding_friction"}, {"unit", "1"}, {"bounds", {0.3, 0.9}},
         {"keys", {{{"experiment", "repose"}, {"key", "pairs.lhs1-lhs1.sliding_friction"}},
                   {{"experiment", "pin"}, {"key", "pairs.lhs1-lhs1.sliding_friction"}}}}},
        {{"name", "surface_energy_J_m2"}, {"unit", "J/m^2"}, {"bounds", {0.01, 0.08}}, {"log_scale", true},
         {"keys", {{{"experiment", "repose"}, {"key", "pairs.lhs1-lhs1.surface_energy_J_m2"}}}}},
        {{"name", "wear_coefficient_m3_J"}, {"unit", "m^3/J"}, {"bounds", {1e-13, 1e-9}}, {"solve", "linear"},
         {"keys", {{{"experiment", "pin"}, {"key", "wear.volume_per_shear_work_m3_J"}}}}}}},
      {"targets",
       {{{"name", "h/r"}, {"experiment", "repose"}, {"field", "angles_deg.h_over_r"}, {"value", hr}, {"sigma", 1.41}, {"unit", "deg"}},
        {{"name", "shear work rate"}, {"experiment", "pin"}, {"field", "shear_work_rate_J_per_m.full_pin"}, {"value", shear},
         {"sigma", 0.03 * std::abs(shear)}, {"unit", "J/m"}},
        {{"name", "R30"}, {"experiment", "pin"}, {"field", "predicted_mass_change_g.R30"}, {"value", r30},
         {"sigma", 0.05 * std::abs(r30)}, {"unit", "g"}, {"depends_linearly_on", "wear_coefficient_m3_J"}}}},
      {"budget", budget},
      {"seed", seed},
      {"batch_size", 1}};
}


// Recovery twin: sliding friction and surface energy (log) searched, the shear-work wear
// coefficient of the pin linear. It is a test of the optimizer (targets made by the engine at known
// parameters), not a model of the lab: grains 4 mm, Young's modulus 1 MPa, a 30 mm tube.
// Two repose heaps of 4 mm grains in a 30 mm x 45 mm tube (~500 grains, 1.5-2 s of one core each):
//  - "dry": surface energy at the config's 1e-7 J/m^2 (no cohesion): its h/r depends on friction
//    only (measured 12 Dec, seed 1: 0.0, 0.9, 1.7, 3.8, 6.1, 4.3, 7.4 deg at mu 0.05, 0.1, 0.15,
//    0.2, 0.3, 0.4, 0.6; seeds 2, 3 at mu 0.2: 3.2, 3.2 deg): steep below mu ~0.3, flat above (the
//    saturating repose-friction law, seed eq. 4.1), so the truth's friction is 0.2;
//  - "cohesive": the same heap with the searched surface energy: at mu 0.2 h/r 5.2, 8.4, 12.7 (seeds
//    2, 3: 13.6, 10.3), 24.8 deg at gamma 0.01, 0.02, 0.03, 0.05 J/m^2 (0.04: 15.8, 8.0, 17.4 over
//    three seeds; 0.06: 19.1, 14.5: saturated and noisy, hence the upper bound 0.045), and 7.0,
//    12.7, 14.3 deg at mu 0.1, 0.2, 0.4 (gamma 0.03): it depends on both; its base radius (43.9,
//    42.1, 41.5, 39.1, 34.8 mm at gamma 0.01-0.05) adds a second view of the surface energy.
// The dry heap fixes friction, the cohesive one then surface energy: no ridge. The bottom angle is
// not a target: on these low heaps the read-out gives 0 at most points; the dry heap's base radius
// is not either (its scatter, 2.8 mm between seeds at one loop site, buried its friction trend).
// The previous heap of 3 mm grains in the same tube (6-9 s per run) at the old truth mu 0.7, gamma
// 0.04 was on the saturated end of the law with cohesion holding the heap: friction came out 0.43 +-
// 0.14 (a ridge, docs/calibration.md); 3 mm grains dry follow the same law (h/r 1.0, 3.5, 10.0, 9.8,
// 11.0 deg at mu 0.05, 0.15, 0.3, 0.5, 0.8) at 4 x the cost.
// sigma: 1.41 deg for each h/r (the lab's sd of one lift, Table 4.10) and 1 mm for the base radius
// (a quarter of a grain diameter); the DEM's own seed-to-seed scatter is measured by the loop (noise
// seeds) and enters the GP noise, the stopping rule and the standard errors. The pin: its predicted
// mass change at R30, linear in k, at a fixed friction (twin_pin).
// The searched parameters of the two-heap twins: sliding friction (0.05-0.8) on the dry and the
// cohesive heap, the surface energy (log, [lo, hi] J/m^2) on the cohesive one; then `more`, if any.
json heap_twin_parameters(double surface_energy_lo, double surface_energy_hi, const json& more = nullptr) {
  const std::string fr = "pairs.lhs1-lhs1.sliding_friction", ge = "pairs.lhs1-lhs1.surface_energy_J_m2";
  json out = {{{"name", "sliding_friction"}, {"unit", "1"}, {"bounds", {0.05, 0.8}},
               {"keys", {{{"experiment", "dry"}, {"key", fr}}, {{"experiment", "cohesive"}, {"key", fr}}}}},
              {{"name", "surface_energy_J_m2"}, {"unit", "J/m^2"}, {"bounds", {surface_energy_lo, surface_energy_hi}}, {"log_scale", true},
               {"keys", {{{"experiment", "cohesive"}, {"key", ge}}}}}};
  if (!more.is_null()) out.push_back(more);
  return out;
}

struct Truth {
  double mu = 0.2, gamma_J_m2 = 0.03, k_m3_J = 2e-11;
};

json twin_job(const json& targets_values, int budget, unsigned long seed) {
  const std::string ge = "pairs.lhs1-lhs1.surface_energy_J_m2";
  json targets = json::array();
  for (const char* heap : {"dry", "cohesive"}) {
    const std::string h = heap;
    targets.push_back({{"name", h + " h/r"}, {"experiment", h}, {"field", "angles_deg.h_over_r"}, {"value", targets_values.at(h + "_h_over_r")},
                       {"sigma", 1.41}, {"unit", "deg"}});
  }
  targets.push_back({{"name", "cohesive base radius"}, {"experiment", "cohesive"}, {"field", "base_radius_m"},
                     {"value", targets_values.at("cohesive_base_radius_m")}, {"sigma", 0.001}, {"unit", "m"}});
  const double r30 = targets_values.at("R30");
  targets.push_back({{"name", "R30"}, {"experiment", "pin"}, {"field", "predicted_mass_change_g.R30"}, {"value", r30},
                     {"sigma", 0.05 * std::abs(r30)}, {"unit", "g"}, {"depends_linearly_on", "wear_coefficient_m3_J"}});
  json dry = twin_repose(0.030, 0.002);
  apply_override(dry, ge, 1e-7);  // no cohesion (the value of repose_quick.json)
  return json{
      {"name", "engine twin: friction, surface energy, wear coefficient"},
      {"simulant", "twin"},
      {"experiments", {{"dry", dry}, {"cohesive", twin_repose(0.030, 0.002)}, {"pin", twin_pin()}}},
      {"parameters",
       heap_twin_parameters(0.01, 0.045,
                            {{"name", "wear_coefficient_m3_J"}, {"unit", "m^3/J"}, {"bounds", {1e-13, 1e-9}}, {"solve", "linear"},
                             {"keys", {{{"experiment", "pin"}, {"key", "wear.volume_per_shear_work_m3_J"}}}}})},
      {"targets", targets},
      {"budget", budget},
      {"seed", seed},
      {"noise_seeds", 2},
      {"batch_size", 1}};
}

// The targets: the engine run at the true parameters (DEM seed 1, as every point of the loop).
json twin_targets(Evaluator& ev, const Truth& t, int threads) {
  JobSpec spec = parse_job_spec(twin_job(json{{"dry_h_over_r", 1.0}, {"cohesive_h_over_r", 1.0}, {"cohesive_base_radius_m", 0.03}, {"R30", -1.0}},
                                         40, 1),
                                ".");
  const std::vector<double> truth = {t.mu, t.gamma_J_m2, t.k_m3_J};
  RunContext ctx;
  ctx.threads = threads;
  json out;
  for (const char* heap : {"dry", "cohesive"}) {
    json a = ev.evaluate(experiment_config(spec, heap, truth), ctx).result;
    out[std::string(heap) + "_h_over_r"] = a.at("angles_deg").at("h_over_r");
    out[std::string(heap) + "_base_radius_m"] = a.at("base_radius_m");
  }
  out["R30"] = ev.evaluate(experiment_config(spec, "pin", truth), ctx).result.at("predicted_mass_change_g").at("R30");
  return out;
}

using test::MemoEvaluator;

int threads_from_env() {
  const char* t = std::getenv("REGOCAL_TEST_THREADS");
  return t ? std::max(1, std::atoi(t)) : 2;
}

}  // namespace

TEST_CASE("shipped calibration jobs parse against the engine's experiments", "[calibration][jobs]") {
  for (const char* name : {"lhs1.json", "lhs1_quick.json", "lms1.json", "lms1_quick.json"}) {
    INFO(name);
    JobSpec spec = load_job_spec(source(std::string("configs/jobs/") + name));
    const bool lms1 = std::string(name).find("lms1") != std::string::npos;
    // LHS-1: friction, surface energy and rolling friction searched, k solved; LMS-1 (no bottom
    // slope) holds friction: its h/r buys the surface energy and its cof the rolling friction.
    REQUIRE(spec.parameters.size() == (lms1 ? 3u : 4u));
    const size_t gamma = lms1 ? 0 : 1, rolling = gamma + 1, k = rolling + 1;
    CHECK(spec.parameters[gamma].name == "surface_energy_J_m2");
    CHECK(spec.parameters[rolling].name == "rolling_friction");
    // One rolling friction for every contact of the grains: heap grain-grain and grain-plate, pin
    // grain-grain, grain-PTFE and grain-steel.
    CHECK(spec.parameters[rolling].keys.size() == 5);
    if (lms1) {
      REQUIRE(spec.held.size() == 1);
      CHECK(spec.held[0].name == "sliding_friction");
    } else {
      // One friction parameter sets the same pair key in both models.
      CHECK(spec.parameters[0].name == "sliding_friction");
      CHECK(spec.parameters[0].keys.size() == 2);
    }
    CHECK(spec.parameters[k].linear);
    CHECK(spec.parameters[k].reference == Approx(1.3e-12));
    double hr = spec.targets[0].value;
    CHECK((hr == Approx(34.03) || hr == Approx(28.92)));
    CHECK(lms1 == (hr == Approx(28.92)));
    // h/r, the bottom slope where the seed has it (LHS-1, Table 3.9), the R15 -> R30 mass change
    // (wear after the early gain has saturated; k solved from it) and the steady cof.
    CHECK(spec.targets.size() == (lms1 ? 3u : 4u));
    CHECK(target_experiments(spec).size() == 2);
    std::map<std::string, const TargetSpec*> by_field;
    for (const auto& t : spec.targets) by_field[t.field] = &t;
    CHECK(by_field.count("angles_deg.bottom") == (lms1 ? 0u : 1u));
    REQUIRE(by_field.count("predicted_mass_change_between_runs_g.R15_R30") == 1);
    const TargetSpec& wear = *by_field.at("predicted_mass_change_between_runs_g.R15_R30");
    CHECK(wear.value == Approx(lms1 ? -0.031 : -0.014));
    CHECK(wear.depends_linearly_on == "wear_coefficient_m3_J");
    CHECK(by_field.count("cof_steady") == 1);
    // No job fixes the batch size: it is the job's threads.
    CHECK(spec.batch_size == 0);
    // Friction (searched or held) and the rolling friction reach the config of both experiments.
    std::vector<double> at(spec.parameters.size());
    if (!lms1) at[0] = 0.61;
    at[gamma] = spec.parameters[gamma].lower;
    at[rolling] = 0.45;
    at[k] = spec.parameters[k].reference;
    json rep = experiment_config(spec, "repose", at);
    json pin = experiment_config(spec, "pin", at);
    const double mu = lms1 ? 0.5 : 0.61;
    CHECK(rep["pairs"]["lhs1-lhs1"]["sliding_friction"].get<double>() == Approx(mu));
    CHECK(pin["pairs"]["lhs1-lhs1"]["sliding_friction"].get<double>() == Approx(mu));
    for (const char* pair : {"lhs1-lhs1", "lhs1-steel_plate"}) CHECK(rep["pairs"][pair]["rolling_friction"].get<double>() == Approx(0.45));
    for (const char* pair : {"lhs1-lhs1", "lhs1-ptfe", "lhs1-steel"}) CHECK(pin["pairs"][pair]["rolling_friction"].get<double>() == Approx(0.45));
    // The grain densities are the simulant's: LMS-1 jobs override LHS-1's 2166.67 / 1300 kg/m^3
    // (configs/simulants/lms1.json: 2600 assumed grain density, 1560 bulk).
    CHECK(rep["materials"]["lhs1"]["density_kg_m3"].get<double>() == Approx(lms1 ? 2600.0 : 2166.67));
    CHECK(pin["materials"]["lhs1"]["density_kg_m3"].get<double>() == Approx(lms1 ? 1560.0 : 1300.0));
    // The quick jobs' heap is the quick fidelity of docs/repose.md's noise/cost table: 1.6 mm grains
    // at 4 common seeds; the standard jobs take the engine's standard default (1.0 mm, one seed).
    if (std::string(name).find("quick") != std::string::npos) {
      CHECK(rep["particles"]["size_distribution"]["radius_m"].get<double>() == Approx(0.8e-3));
      CHECK(rep["replicates"]["count"].get<int>() == 4);
      // The pin at 16 common seeds (its cof scatters 0.055 between seeds at 4 and 8 mm of sliding
      // alike; the mean of 16 has 0.014, half the lab's sigma, at ~4 s CPU per seed): every target
      // then carries its seed sd, the noise floor comes from the replicates, no noise seed set runs.
      CHECK(pin["replicates"]["count"].get<int>() == 16);
      CHECK(spec.noise_seeds == 0);
      CHECK(spec.parameters[gamma].upper == Approx(0.045));  // Bond-scaled 0.1 mJ/m^2 at 1.6 mm
    } else {
      CHECK(rep["fidelity"] == "standard");
      CHECK(!rep["particles"].contains("size_distribution"));
      CHECK(spec.parameters[gamma].upper == Approx(0.018));  // Bond-scaled 0.1 mJ/m^2 at 1.0 mm
    }
  }
}

namespace {

// One line per loop point (searched parameters -> outputs, chi^2) and the estimates, for the log.
std::string twin_summary(const CalibrationResult& r) {
  std::ostringstream out;
  out << "engine twin: stop " << r.stop_reason << ", " << r.evaluations_simulated << " evaluations, misfit " << r.misfit << " (surrogate "
      << r.surrogate_misfit << ", threshold " << r.misfit_threshold << "), " << r.probe_points << " probe points";
  for (const auto& p : r.parameters) out << "; " << p.name << " = " << p.value << " +- " << p.stderr_;
  for (const auto& t : r.residuals) out << "; " << t.name << " target " << t.measured << " check " << t.simulated << " noise_sd " << t.noise_sd;
  // Each surrogate's length scales (unit box): a short one makes its slope at the optimum unreliable.
  for (size_t j = 0; j < r.surrogates.size(); ++j) {
    const GaussianProcess* gp = r.surrogates[j].gp();
    if (!gp) continue;
    out << "\n  GP " << j << " length scales";
    const auto& l = gp->hyperparameters().length_scales;
    for (Eigen::Index k = 0; k < l.size(); ++k) out << " " << l(k);
    out << ", noise " << gp->hyperparameters().noise_variance;
  }
  for (Eigen::Index i = 0; i < r.points.rows(); ++i) {
    out << "\n  ";
    for (Eigen::Index k = 0; k < r.points.cols(); ++k) out << r.points(i, k) << " ";
    out << "->";
    for (Eigen::Index j = 0; j < r.outputs.cols(); ++j) out << " " << r.outputs(i, j);
    out << "  chi2 " << r.misfit_history[static_cast<size_t>(i)];
  }
  return out.str();
}

// Runs the calibration of a twin job and prints its summary (as a warning, so it shows in CTest logs).
CalibrationResult calibrate_twin(const JobSpec& spec, Evaluator& ev, int threads) {
  CalibrationOptions options;
  options.threads = threads;
  CalibrationResult r = calibrate(spec, ev, options);
  WARN(twin_summary(r));
  return r;
}

// The wear coefficient: R30 of the check run (the pin's config does not depend on the searched
// parameters and its face is rigid, so R30 is exactly linear in k); its error carries the pin's
// seed-to-seed scatter (~30 % in R30 between seeds, measured by the noise seeds).
void check_wear_coefficient(const ParameterEstimate& k, const Truth& truth) {
  CHECK(std::abs(k.value - truth.k_m3_J) <= 0.05 * truth.k_m3_J);
  CHECK_FALSE(k.clipped);
  CHECK(k.stderr_ > 0.05 * k.value);  // the pin's scatter is in it
  CHECK(k.stderr_ < k.value);         // not absurd: k is known to better than a factor 2
}

}  // namespace

// Friction and surface energy searched, k linear (the twin above: a dry and a cohesive heap, the
// pin). It replaces the friction-known test of the previous twin (surface energy alone searched), which
// it contains. Measured 12 Dec (1 thread, 65 s CPU, 70 s wall at load ~2, 204 s at load ~4 on 2
// cores): stop "stalled" after 35 simulated evaluations (budget 52); friction 0.215 +- 0.156 (truth
// 0.2, 0.1 standard errors off), surface energy 0.0284 +- 0.0053 J/m^2 (truth 0.03, ln ratio 0.054 =
// 0.29 standard errors), k 2.000e-11 +- 0.60e-11; surrogate misfit 1.12, threshold 11.2; the check
// run's misfit 42.7 (its cohesive h/r 20.3 against 12.7: an outlier heap). Noise floor measured by
// the loop: dry h/r 1.38 deg, cohesive h/r 1.84 deg, cohesive base radius 2.4 mm, R30 8.9e-5 g.
// docs/calibration.md "Recovery test with the engine (twin)".
// Measured 21 Dec with the loop's probes (bayes_loop.hpp step 5), the posterior errors and the
// budget at 88 (at 52 the probes had no room), loop seeds 1-4 (REGOCAL_TWIN_LOOP_SEED): all pass;
// docs/calibration.md, "Errors from the surrogate posterior".
TEST_CASE("engine twin: friction, surface energy and wear coefficient are recovered", "[calibration][engine][engine_twin]") {
  const int threads = threads_from_env();
  const Truth truth;
  MemoEvaluator ev;
  json targets = twin_targets(ev, truth, threads);
  const int budget = 88;  // DEM evaluations, 3 per point (the pin's are cached after the first), the check included
  // REGOCAL_TWIN_LOOP_SEED (default 1) runs the same test at another seed of the loop's design and
  // acquisition, to check that a pass is not one lucky draw (docs/calibration.md, "Is a pass luck?").
  const char* loop_seed = std::getenv("REGOCAL_TWIN_LOOP_SEED");
  JobSpec spec = parse_job_spec(twin_job(targets, budget, loop_seed ? std::strtoul(loop_seed, nullptr, 10) : 1), ".");
  CalibrationResult r = calibrate_twin(spec, ev, threads);
  INFO(twin_summary(r));
  CHECK(r.evaluations_simulated <= budget);
  REQUIRE(r.parameters.size() == 3);
  REQUIRE(r.residuals.size() == 4);
  const auto& mu = r.parameters[0];
  const auto& gamma = r.parameters[1];
  // The loop measured both heaps' seed-to-seed scatter (noise seeds at the incumbent).
  CHECK(r.residuals[0].noise_sd > 0.02);
  CHECK(r.residuals[1].noise_sd > 0.1);
  // Floors no honest error goes below: ~1.4 deg of sigma on h/r moving ~25 deg per unit of friction
  // (dry heap, mu 0.1-0.3) cannot fix friction better than ~0.02 (the first twin reported 0.002),
  // and h/r moving ~20 deg per unit of ln gamma (cohesive heap) not ln gamma better than ~2 %.
  CHECK(mu.stderr_ >= 0.005);
  CHECK(gamma.stderr_ >= 0.02 * gamma.value);
  // The errors are the surrogate posterior's (optimizer/surrogate_posterior.hpp): the truth within
  // 2 of them (ln gamma: its search coordinate; the Gauss-Newton errors of the surrogate means'
  // local slope failed this at loop seeds 3 and 4, 2-3x too small), and not absurd: below half the
  // search range. They are wide on this twin, honestly: its dry heap (h/r 3.8 deg at the truth)
  // reads 4-7 deg anywhere above mu 0.3 against a sigma_eff of ~2 deg, so friction 0.4 is not
  // excluded (measured at loop seeds 1-4: friction sd 0.12-0.20, ln gamma sd 0.38-0.44).
  CHECK(std::abs(mu.value - truth.mu) <= 2.0 * mu.stderr_);
  CHECK(mu.stderr_ < 0.5 * (mu.upper - mu.lower));
  CHECK(std::abs(std::log(gamma.value / truth.gamma_J_m2)) <= 2.0 * gamma.stderr_ / gamma.value);
  CHECK(gamma.stderr_ / gamma.value < 0.5 * std::log(gamma.upper / gamma.lower));
  // The estimates (the surrogates' best fit) recover the truth better than those errors say. Their
  // error is dominated by the targets' own realisation (one heap at the truth, common to every loop
  // seed): the dry heap's 1.4 deg scatter on ~25 deg per unit of friction, the cohesive heap's 2.3
  // deg on ~11 deg per unit of ln gamma, so ~0.06 in friction and ~0.2 in ln gamma per sd. Held to
  // 2 of those sds, rounded up: friction within 0.15, gamma within a factor 1.5. Measured at loop
  // seeds 1-4: engine 0.4.0 friction 0.202-0.233, gamma 0.0280-0.0347 J/m^2; engine 0.5.0 (another
  // realisation of the target heaps) friction 0.209-0.284, gamma 0.0366-0.0395.
  CHECK(std::abs(mu.value - truth.mu) <= 0.15);
  CHECK(std::abs(std::log(gamma.value / truth.gamma_J_m2)) <= std::log(1.5));
  check_wear_coefficient(r.parameters[2], truth);
  // The surrogates at the optimum reproduce the targets within the measured uncertainty. The check
  // run (one DEM heap) is not held to it: the cohesive heap has outliers (h/r 8.0 against 15.8, 17.4
  // deg at the same parameters, seeds 1-3), and the check run of this test lands 3 sd off.
  CHECK(r.surrogate_misfit <= 2.0 * r.misfit_threshold);
  CHECK(std::isfinite(r.misfit));
}

TEST_CASE("engine twin: a repose-only fit of friction and surface energy reports the ridge and the pin experiment",
          "[calibration][engine][ridge]") {
  // One repose angle cannot separate friction from cohesion (both steepen the heap): the fit must
  // say that they trade off, and point to the job's pin-on-disc experiment (whose friction reading
  // depends on the same friction but not on the repose model's surface energy) as the breaker.
  const int threads = threads_from_env();
  MemoEvaluator ev;
  json job = ridge_job(json{{"h_over_r", 12.0}, {"shear", 1.0}, {"R30", -1.0}}, 16, 1);
  job["parameters"].erase(2);                  // no wear coefficient
  job["targets"] = json::array({job["targets"][0]});  // only the repose angle
  JobSpec spec = parse_job_spec(job, ".");
  REQUIRE(target_experiments(spec) == std::vector<std::string>{"repose"});
  CalibrationOptions options;
  options.threads = threads;
  CalibrationResult r = calibrate(spec, ev, options);
  INFO("stop " << r.stop_reason << ", misfit " << r.misfit << ", ridge: " << r.ridge.breaker);
  REQUIRE(r.ridge.present);
  // One target, two parameters: J'J has rank <= 1. Which parameters the flat direction involves
  // depends on where on the iso-angle curve the optimum lies (measured: pure friction, the repose
  // surrogate being flat in friction there), so only "at least one" is asserted.
  CHECK_FALSE(r.ridge.parameters.empty());
  CHECK(r.ridge.breaker.find("Experiment 'pin'") != std::string::npos);
  WARN("repose-only ridge: " << to_json(r)["ridge"].dump());
}

namespace {

// The efficiency benchmark's twin (issue 14, item 5; docs/calibration.md, "Benchmark: DEM
// evaluations to a determined answer"): friction and surface energy searched on a dry and a
// cohesive heap of 3 mm grains in the 30 mm tube (~1,270 grains, 2.6-4 s of one core per seed),
// rolling friction 0.3 so that the heaps respond (24 Dec, means of seeds 1-3: dry h/r 6.1 / 10.8 /
// 17.1 deg at friction 0.1 / 0.2 / 0.4; at friction 0.2 the cohesive h/r 18.8 / 28.5 deg and base
// radius 34.9 / 30.6 mm at gamma 0.01 / 0.03 J/m^2), every point the mean of 3 common seeds. The
// sigmas are a 3-heap mean's seed scatter in that pilot (one heap: dry h/r ~1.7 deg, cohesive h/r
// ~3 deg, base radius ~2.5 mm), so the targets are as precise as the model's own evaluations.
struct EfficiencyTruth {
  double mu = 0.25, gamma_J_m2 = 0.02;
};
constexpr int kEfficiencyReplicates = 3;

json efficiency_heap(double surface_energy_J_m2, long seed) {
  json c = twin_repose(0.030, 0.0015);
  apply_override(c, "pairs.lhs1-lhs1.rolling_friction", 0.3);
  apply_override(c, "pairs.lhs1-lhs1.surface_energy_J_m2", surface_energy_J_m2);
  apply_override(c, "seed", seed);
  apply_override(c, "replicates", json{{"count", kEfficiencyReplicates}});
  return c;
}

// The job of benchmark seed s: its DEM seeds 10 s .. 10 s + 2 at every point of every method (so
// BOBYQA too sees another realisation at each s), the targets made at seeds 1000 + 10 s .. + 2.
json efficiency_job(const json& targets, int seed, int budget) {
  const long dem_seed = 10L * seed;
  return json{
      {"name", "efficiency twin: friction, surface energy"},
      {"simulant", "twin"},
      {"experiments", {{"dry", efficiency_heap(1e-7, dem_seed)}, {"cohesive", efficiency_heap(0.02, dem_seed)}}},
      {"parameters", heap_twin_parameters(0.005, 0.05)},
      {"targets",
       {{{"name", "dry h/r"}, {"experiment", "dry"}, {"field", "angles_deg.h_over_r"}, {"value", targets.at("dry_h_over_r")},
         {"sigma", 1.0}, {"unit", "deg"}},
        {{"name", "cohesive h/r"}, {"experiment", "cohesive"}, {"field", "angles_deg.h_over_r"}, {"value", targets.at("cohesive_h_over_r")},
         {"sigma", 1.7}, {"unit", "deg"}},
        {{"name", "cohesive base radius"}, {"experiment", "cohesive"}, {"field", "base_radius_m"},
         {"value", targets.at("cohesive_base_radius_m")}, {"sigma", 0.0015}, {"unit", "m"}}}},
      {"budget", budget},
      {"seed", seed},
      {"batch_size", 1}};
}

json efficiency_targets(Evaluator& ev, const EfficiencyTruth& t, int seed, int threads) {
  RunContext ctx;
  ctx.threads = threads;
  json dry = efficiency_heap(1e-7, 1000L + 10L * seed), cohesive = efficiency_heap(t.gamma_J_m2, 1000L + 10L * seed);
  apply_override(dry, "pairs.lhs1-lhs1.sliding_friction", t.mu);
  apply_override(cohesive, "pairs.lhs1-lhs1.sliding_friction", t.mu);
  const json d = ev.evaluate(dry, ctx).result, c = ev.evaluate(cohesive, ctx).result;
  return json{{"dry_h_over_r", d.at("angles_deg").at("h_over_r")},
              {"cohesive_h_over_r", c.at("angles_deg").at("h_over_r")},
              {"cohesive_base_radius_m", c.at("base_radius_m")}};
}

// The bar luck cannot clear (issue 14, item 5): every searched parameter within 2 of its standard
// errors of the truth (ln for a log-scale one) and determined (a standard error no wider than 15 %
// of its search range, parameter_determined), and the answer's DEM misfit within the threshold.
bool answer_succeeds(const std::vector<ParameterEstimate>& searched, const std::vector<double>& truth, double misfit, double threshold) {
  if (!(misfit <= threshold) || searched.size() != truth.size()) return false;
  for (size_t k = 0; k < searched.size(); ++k) {
    const ParameterEstimate& p = searched[k];
    const double off = p.log_scale ? std::abs(std::log(p.value / truth[k])) : std::abs(p.value - truth[k]);
    const double se = p.log_scale ? p.stderr_ / p.value : p.stderr_;
    if (!(off <= 2.0 * se) || !parameter_determined(p)) return false;
  }
  return true;
}

json estimates_json(const std::vector<ParameterEstimate>& ps) {
  json out = json::array();
  for (const auto& p : ps) out.push_back({{"name", p.name}, {"value", p.value}, {"stderr", p.stderr_}, {"determined", parameter_determined(p)}});
  return out;
}

// The surrogate loop at budgets of 6, 8, ... points (2 evaluations each, plus the check) until its
// answer succeeds: the loop is deterministic and the memo serves the points a smaller budget ran,
// so each budget is the loop a user with that budget would run; its count is the evaluations that
// run requested, its check included.
json surrogate_to_success(const json& targets, int seed, int cap, const std::vector<double>& truth, Evaluator& ev, int threads) {
  json out = {{"evaluations_to_success", -1}, {"budgets", json::array()}};
  for (int points = 6; 2 * (points + 1) <= cap; points += 2) {
    const JobSpec spec = parse_job_spec(efficiency_job(targets, seed, 2 * (points + 1)), ".");
    CalibrationOptions options;
    options.threads = threads;
    const CalibrationResult r = calibrate(spec, ev, options);
    const int evaluations = r.evaluations_simulated + r.evaluations_cached;
    const bool ok = answer_succeeds(r.parameters, truth, r.misfit, r.misfit_threshold);
    out["budgets"].push_back({{"budget", spec.budget}, {"evaluations", evaluations}, {"stop_reason", r.stop_reason}, {"misfit", r.misfit},
                              {"threshold", r.misfit_threshold}, {"parameters", estimates_json(r.parameters)}, {"success", ok}});
    if (ok) {
      out["evaluations_to_success"] = evaluations;
      break;
    }
    // A loop that stopped "converged" before its budget may still do otherwise with more: its
    // probes of an undetermined direction need budget left (measured: converged at 8 points with
    // the surface energy undetermined, no room to probe), so every budget up to the cap is run.
  }
  return out;
}

// A baseline judged after each of its points with the calibration's own errors (baseline_estimate).
json baseline_to_success(const JobSpec& spec, const BaselineResult& b, const std::vector<double>& truth) {
  json out = {{"evaluations", b.evaluations}, {"points", b.points.rows()}, {"evaluations_to_success", -1}, {"best_misfit", b.best_misfit},
              {"best_values", b.best_values}};
  for (int n = 3; n <= b.points.rows(); ++n) {
    const BaselineEstimate e = baseline_estimate(spec, b, n);
    if (answer_succeeds(e.estimate.parameters, truth, e.misfit, e.estimate.misfit_threshold)) {
      out["evaluations_to_success"] = e.evaluations;
      break;
    }
  }
  if (b.points.rows() >= 2) {
    const BaselineEstimate last = baseline_estimate(spec, b, static_cast<int>(b.points.rows()));
    out["final"] = {{"misfit", last.misfit}, {"threshold", last.estimate.misfit_threshold}, {"parameters", estimates_json(last.estimate.parameters)}};
  }
  return out;
}

}  // namespace

// Benchmark (not run by CTest; bench/calibration_bench.sh efficiency): DEM evaluations until a
// method's answer is one luck cannot give (answer_succeeds), on the efficiency twin above at
// benchmark seeds 1..REGOCAL_BENCH_SEEDS (default 5): the surrogate loop, NLopt BOBYQA on the DEM
// from the box centre, and the best of N points of a maximin Latin hypercube, each capped at
// REGOCAL_BENCH_MAX_EVALUATIONS (default 60: 30 points of 2 heaps). An evaluation is one
// experiment config run, the mean of its 3 replicate seeds. Writes REGOCAL_BENCH_OUT (JSON).
TEST_CASE("benchmark: DEM evaluations to a determined answer on the efficiency twin", "[.bench][calibration_bench]") {
  const int threads = threads_from_env();
  const char* s = std::getenv("REGOCAL_BENCH_SEEDS");
  const int seeds = s ? std::max(1, std::atoi(s)) : 5;
  const char* cap_env = std::getenv("REGOCAL_BENCH_MAX_EVALUATIONS");
  const int cap = cap_env ? std::max(8, std::atoi(cap_env)) : 60;
  const EfficiencyTruth truth;
  const std::vector<double> truth_values = {truth.mu, truth.gamma_J_m2};
  MemoEvaluator ev;
  json out = {{"truth", {{"sliding_friction", truth.mu}, {"surface_energy_J_m2", truth.gamma_J_m2}}},
              {"replicates", kEfficiencyReplicates}, {"max_evaluations", cap}, {"runs", json::array()}};
  auto write = [&] {
    if (const char* path = std::getenv("REGOCAL_BENCH_OUT")) std::ofstream(path) << out.dump(2) << "\n";
  };
  for (int seed = 1; seed <= seeds; ++seed) {
    const json targets = efficiency_targets(ev, truth, seed, threads);
    json run = {{"seed", seed}, {"targets", targets}};
    run["surrogate"] = surrogate_to_success(targets, seed, cap, truth_values, ev, threads);
    const JobSpec spec = parse_job_spec(efficiency_job(targets, seed, cap), ".");
    const double no_stop = -std::numeric_limits<double>::infinity();  // judged afterwards, point by point
    run["bobyqa"] = baseline_to_success(spec, run_direct_bobyqa(spec, ev, cap, no_stop, threads), truth_values);
    run["lhs"] = baseline_to_success(spec, run_lhs_best_of_n(spec, ev, cap / 2, no_stop, threads), truth_values);
    out["runs"].push_back(run);
    out["engine_runs_simulated"] = ev.simulated;
    out["engine_cpu_s"] = ev.cpu_s;
    write();
    WARN("seed " << seed << ": surrogate " << run["surrogate"]["evaluations_to_success"] << ", bobyqa " << run["bobyqa"]["evaluations_to_success"]
                 << ", lhs " << run["lhs"]["evaluations_to_success"]);
  }
  // The benchmark measures; it asserts only that every method ran at every seed.
  CHECK(out["runs"].size() == static_cast<size_t>(seeds));
}


namespace {

// The two-fidelity twin (issue 14, item 4): the recovery twin's dry and cohesive heaps with 3 mm
// grains as the expensive fidelity and 4 mm grains (the recovery twin's, ~0.3 of the CPU) as the
// cheap one, both at 2 replicate seeds (their seed sd is the noise floor); friction and surface
// energy searched, no pin (the question is the heap's fidelity).
json two_fidelity_twin_job(const json& targets_values, unsigned long seed, double relative_cost, bool cheap) {
  const std::string ge = "pairs.lhs1-lhs1.surface_energy_J_m2";
  json dry = twin_repose(0.030, 0.0015), cohesive = twin_repose(0.030, 0.0015);
  apply_override(dry, ge, 1e-7);
  for (json* c : {&dry, &cohesive}) apply_override(*c, "replicates", json{{"count", 2}});
  json job = {
      {"name", "two-fidelity engine twin"},
      {"simulant", "twin"},
      {"experiments", {{"dry", dry}, {"cohesive", cohesive}}},
      {"parameters", heap_twin_parameters(0.01, 0.045)},
      {"targets",
       {{{"name", "dry h/r"}, {"experiment", "dry"}, {"field", "angles_deg.h_over_r"}, {"value", targets_values.at("dry_h_over_r")},
         {"sigma", 1.41}, {"unit", "deg"}},
        {{"name", "cohesive h/r"}, {"experiment", "cohesive"}, {"field", "angles_deg.h_over_r"},
         {"value", targets_values.at("cohesive_h_over_r")}, {"sigma", 1.41}, {"unit", "deg"}},
        {{"name", "cohesive base radius"}, {"experiment", "cohesive"}, {"field", "base_radius_m"},
         {"value", targets_values.at("cohesive_base_radius_m")}, {"sigma", 0.001}, {"unit", "m"}}}},
      {"budget", 40},
      {"seed", seed},
      {"batch_size", 1}};
  if (cheap) {
    // 4 mm grains; the kinetic-energy thresholds scale with r^3 (twin_repose).
    const json big = {{"particles.size_distribution", {{"kind", "monodisperse"}, {"radius_m", 0.002}}},
                      {"fill.kinetic_energy_per_particle_J", 1e-9 * std::pow(2.0, 3)},
                      {"rest.kinetic_energy_per_particle_J", 1e-9 * std::pow(2.0, 3)}};
    job["cheap_fidelity"] = {{"relative_cost", relative_cost}, {"experiments", {{"dry", big}, {"cohesive", big}}}};
  }
  return job;
}

json method_summary(const CalibrationResult& r, const MemoEvaluator& ev, double cpu_to_threshold, const Truth& truth) {
  json params = json::array();
  bool recovered = true;
  const double values[2] = {truth.mu, truth.gamma_J_m2};
  for (size_t k = 0; k < 2; ++k) {
    const auto& p = r.parameters[k];
    const bool within = std::abs(p.value - values[k]) <= 2.0 * p.stderr_;
    recovered = recovered && within && p.determined;
    params.push_back({{"name", p.name}, {"value", p.value}, {"stderr", p.stderr_}, {"within_2_stderr", within}, {"determined", p.determined}});
  }
  return json{{"stop_reason", r.stop_reason}, {"cpu_s", ev.cpu_s}, {"cpu_s_to_threshold", cpu_to_threshold}, {"check_misfit", r.misfit},
              {"threshold", r.misfit_threshold}, {"recovered", recovered}, {"parameters", params},
              {"fidelities", r.fidelities.is_null() ? json() : r.fidelities}};
}

}  // namespace

TEST_CASE("benchmark: CPU seconds of a two-fidelity calibration against expensive runs alone, engine twin",
          "[.bench][multifidelity_bench]") {
  const char* s = std::getenv("REGOCAL_BENCH_SEEDS");
  const int seeds = s ? std::max(1, std::atoi(s)) : 3;
  const Truth truth;
  RunContext one;
  one.threads = 1;
  // Targets: 4-seed means of the expensive fidelity at the truth; the cheap fidelity's cost ratio
  // measured at the truth on seed 1.
  JobSpec probe = parse_job_spec(two_fidelity_twin_job(json{{"dry_h_over_r", 1.0}, {"cohesive_h_over_r", 1.0}, {"cohesive_base_radius_m", 0.03}},
                                                       1, 0.3, true),
                                 ".");
  const std::vector<double> at_truth = {truth.mu, truth.gamma_J_m2};
  MemoEvaluator ratio_ev;
  json targets;
  for (const char* heap : {"dry", "cohesive"}) {
    json c = experiment_config(probe, heap, at_truth);
    apply_override(c, "replicates", json{{"count", 4}});
    json a = ratio_ev.evaluate(c, one).result;
    targets[std::string(heap) + "_h_over_r"] = a.at("angles_deg").at("h_over_r");
    targets[std::string(heap) + "_base_radius_m"] = a.at("base_radius_m");
  }
  const double expensive_cpu = ratio_ev.cpu_s / 4.0;  // per seed, both heaps
  MemoEvaluator cheap_ev;
  for (const char* heap : {"dry", "cohesive"}) {
    json c = experiment_config(probe, heap, at_truth, true);
    apply_override(c, "replicates", json{{"count", 1}});
    cheap_ev.evaluate(c, one);
  }
  const double relative_cost = std::round(100.0 * cheap_ev.cpu_s / expensive_cpu) / 100.0;
  json out = {{"truth", {{"sliding_friction", truth.mu}, {"surface_energy_J_m2", truth.gamma_J_m2}}},
              {"targets", targets},
              {"expensive_cpu_s_per_seed", expensive_cpu},
              {"cheap_cpu_s_per_seed", cheap_ev.cpu_s},
              {"relative_cost", relative_cost},
              {"runs", json::array()}};
  for (int seed = 1; seed <= seeds; ++seed) {
    json run = {{"seed", seed}};
    for (const bool cheap : {false, true}) {
      JobSpec spec = parse_job_spec(two_fidelity_twin_job(targets, static_cast<unsigned long>(seed), relative_cost, cheap), ".");
      MemoEvaluator ev;
      std::vector<std::pair<double, double>> progress;  // (CPU s so far, best expensive DEM misfit so far)
      CalibrationOptions options;
      options.threads = 1;
      options.progress = [&](const CalibrationProgress& p) { progress.emplace_back(ev.cpu_s, p.best_misfit); };
      CalibrationResult r = calibrate(spec, ev, options);
      double to_threshold = -1.0;
      for (const auto& [cpu, best] : progress) {
        if (best <= r.misfit_threshold) {
          to_threshold = cpu;
          break;
        }
      }
      run[cheap ? "two_fidelity" : "expensive_only"] = method_summary(r, ev, to_threshold, truth);
    }
    out["runs"].push_back(run);
    if (const char* path = std::getenv("REGOCAL_BENCH_OUT")) std::ofstream(path) << out.dump(2) << "\n";
    WARN("seed " << seed << ": " << run.dump());
  }
  CHECK(out["runs"].size() == static_cast<size_t>(seeds));
}
