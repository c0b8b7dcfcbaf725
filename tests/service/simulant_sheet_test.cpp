// Simulant sheets and the jobs built from them (service/common/simulant_{sheet,job}.hpp): the
// shipped sheets give the shipped jobs in substance, fewer measurements give fewer parameters with
// the reason, and a bad sheet is refused naming its field.
#include <cmath>
#include <set>

#include "optimizer/diagnosis/diagnosis.hpp"
#include "service/common/job_input.hpp"
#include "service/common/simulant_job.hpp"
#include "service/http/experiment_library.hpp"
#include "service_test_support.hpp"

using namespace regocal;
using regocal::test::ScratchDir;

namespace {

const std::string kRoot = REGOCAL_SOURCE_DIR;

json shipped_sheet(const std::string& name) { return load_json_file(kRoot + "/configs/simulants/" + name + ".json"); }

SimulantSheet sheet_of(const std::string& name) { return parse_simulant_sheet(shipped_sheet(name)); }

// The canonical config an experiment of a job runs at `values` (the lab record's free-text source
// left out: it is an echo, not physics).
json canonical_run(const JobSpec& spec, const std::string& id, const std::vector<double>& values) {
  json config = experiment_config(spec, id, values);
  const json replicates = config.contains("replicates") ? config["replicates"] : json();
  config.erase("replicates");  // the replicate set around the run; compared as written
  json c = canonical_form(config);
  if (c.contains("lab")) c["lab"].erase("source");
  c["replicates"] = replicates;
  return c;
}

json pin_lab(const JobSpec& spec) {
  json config = experiment_config(spec, "pin", {1e-12});
  config.erase("replicates");
  return canonical_form(config)["lab"];
}

// "In substance": the same experiments running the same configs at the same parameter values, the
// same parameters (names, bounds, scale, solve), the same targets (field, value, sigma within the
// rounding of the shipped files), the same budget and noise seeds.
void check_same_job(const JobSpec& built, const JobSpec& shipped) {
  REQUIRE(built.parameters.size() == shipped.parameters.size());
  std::vector<double> values;
  for (size_t i = 0; i < built.parameters.size(); ++i) {
    const ParameterSpec &a = built.parameters[i], &b = shipped.parameters[i];
    INFO(b.name);
    CHECK(a.name == b.name);
    CHECK(a.lower == b.lower);
    CHECK(a.upper == b.upper);
    CHECK(a.log_scale == b.log_scale);
    CHECK(a.linear == b.linear);
    values.push_back(a.linear ? a.reference : std::sqrt(std::abs(a.lower * a.upper)));
  }
  REQUIRE(built.experiments.size() == shipped.experiments.size());
  for (const auto& [id, config] : shipped.experiments) {
    INFO(id);
    REQUIRE(built.experiments.count(id));
    CHECK(canonical_run(built, id, values) == canonical_run(shipped, id, values));
  }
  REQUIRE(built.targets.size() == shipped.targets.size());
  for (const auto& t : shipped.targets) {
    INFO(t.name);
    auto it = std::find_if(built.targets.begin(), built.targets.end(), [&](const TargetSpec& b) {
      return b.experiment == t.experiment && b.field == t.field && std::abs(b.value - t.value) <= 1e-3 * std::abs(t.value);
    });
    REQUIRE(it != built.targets.end());
    CHECK(it->sigma == Approx(t.sigma).epsilon(0.01));
    CHECK(it->unit == t.unit);
    CHECK(it->depends_linearly_on == t.depends_linearly_on);
  }
  CHECK(built.budget == shipped.budget);
  CHECK(built.noise_seeds == shipped.noise_seeds);
  CHECK(built.seed == shipped.seed);
  // Held parameters: the same names and values (they reach the runs, compared above).
  REQUIRE(built.held.size() == shipped.held.size());
  for (size_t i = 0; i < built.held.size(); ++i) {
    CHECK(built.held[i].name == shipped.held[i].name);
    CHECK(built.held[i].value == shipped.held[i].value);
    CHECK(built.held[i].keys.size() == shipped.held[i].keys.size());
  }
}

// A sheet with one measurement and the tests it needs.
json one_measurement_sheet(const json& measurement) {
  json s = shipped_sheet("lhs1");
  s["name"] = "ONE-1";
  s["measurements"] = json::array({measurement});
  return s;
}

const json kHoverR = {{"name", "h/r"}, {"test", "repose_cylinder_lift"}, {"operator", "h_over_r"}, {"unit", "deg"},
                      {"replicates", {33.7, 36.4, 32.7}}, {"source", "a lab notebook"}};

void require_refused(const json& sheet, const std::string& field, const std::string& words) {
  try {
    parse_simulant_sheet(sheet);
    FAIL("the sheet was accepted; expected a refusal at " << field);
  } catch (const ConfigError& e) {
    CHECK(e.field() == field);
    CHECK_THAT(e.what(), Catch::Contains(words));
  }
}

}  // namespace

TEST_CASE("the shipped sheets give the shipped calibration jobs in substance", "[service][simulant]") {
  struct Case {
    const char *sheet, *fidelity, *job;
  };
  for (const Case& c : {Case{"lms1", "quick", "lms1_quick"}, Case{"lms1", "standard", "lms1"}, Case{"lhs1", "quick", "lhs1_quick"},
                        Case{"lhs1", "standard", "lhs1"}}) {
    INFO(c.sheet << " " << c.fidelity);
    const json job = calibration_job_from_sheet(sheet_of(c.sheet), c.fidelity);
    const JobSpec built = parse_calibration_input({job, ".", c.sheet});
    const JobSpec shipped = load_job_spec(kRoot + "/configs/jobs/" + c.job + ".json");
    check_same_job(built, shipped);
    CHECK(built.simulant == shipped.simulant);
    // The job says where each target came from and what it left out.
    CHECK(job["_built_from_sheet"]["targets"].size() == built.targets.size());
    CHECK(job["_built_from_sheet"]["measurements_left_out"].size() == sheet_of(c.sheet).measurements.size() - built.targets.size());
  }
  CHECK_THROWS_WITH(calibration_job_from_sheet(sheet_of("lms1"), "fast"), Catch::Contains("fidelity") && Catch::Contains("quick, standard"));
}

TEST_CASE("the shipped sheets give the shipped diagnosis specs in substance", "[service][simulant]") {
  for (const char* name : {"lms1", "lhs1"}) {
    INFO(name);
    const json built_json = diagnosis_spec_from_sheet(sheet_of(name));
    const DiagnosisSpec built = parse_diagnosis_input({built_json, ".", name});
    const DiagnosisSpec shipped = load_diagnosis_spec(kRoot + "/configs/jobs/diagnose_" + name + "_quick.json");
    JobSpec a = built.job, b = shipped.job;
    a.noise_seeds = b.noise_seeds;
    check_same_job(a, b);
    // Target info: the same group, replicates, covariates and lab operator per target field/value.
    for (size_t i = 0; i < shipped.job.targets.size(); ++i) {
      const TargetSpec& t = shipped.job.targets[i];
      INFO(t.name);
      size_t k = 0;
      while (k < built.job.targets.size() && !(built.job.targets[k].field == t.field && std::abs(built.job.targets[k].value - t.value) < 1e-3 * std::abs(t.value) + 1e-12)) ++k;
      REQUIRE(k < built.job.targets.size());
      CHECK(built.targets[k].group == shipped.targets[i].group);
      CHECK(built.targets[k].replicates == shipped.targets[i].replicates);
      CHECK(built.targets[k].covariates == shipped.targets[i].covariates);
      CHECK(built.targets[k].lab_operator == shipped.targets[i].lab_operator);
    }
    REQUIRE(built.probes.size() == shipped.probes.size());
    CHECK(built.probes[0].target.field == shipped.probes[0].target.field);
    REQUIRE(built.holdouts.size() == 1);
    CHECK(built.holdouts[0].predict.size() == 2);
    CHECK(built.holdouts[0].fit.size() == shipped.holdouts[0].fit.size());
    CHECK(built.seeds == shipped.seeds);
    CHECK(built.max_effects == shipped.max_effects);
    CHECK(built.max_refits == shipped.max_refits);
    CHECK(built.refit_budget == 12);
    CHECK(built.refits == "local");
    CHECK(built.refits == shipped.refits);
    REQUIRE(built.effects.size() == shipped.effects.size());
    for (size_t e = 0; e < shipped.effects.size(); ++e) {
      INFO(shipped.effects[e].name);
      CHECK(built.effects[e].name == shipped.effects[e].name);
      CHECK(built.effects[e].parameters[0].lower == shipped.effects[e].parameters[0].lower);
      CHECK(built.effects[e].parameters[0].upper == shipped.effects[e].parameters[0].upper);
    }
    // The cohesion effect's range is scaled to the heap's 1.6 mm grains (configs/simulant_jobs.json).
    auto cohesion = std::find_if(built.effects.begin(), built.effects.end(), [](const Effect& e) { return e.name == "cohesion"; });
    REQUIRE(cohesion != built.effects.end());
    CHECK(cohesion->parameters[0].upper == 0.045);
  }
}

TEST_CASE("a sheet with only an h/r measurement gives a job with one searched parameter and says why", "[service][simulant]") {
  const json job = calibration_job_from_sheet(parse_simulant_sheet(one_measurement_sheet(kHoverR)), "quick");
  const JobSpec spec = parse_calibration_input({job, ".", "one"});
  REQUIRE(spec.parameters.size() == 1);
  CHECK(spec.parameters[0].name == "surface_energy_J_m2");
  CHECK(spec.parameters[0].log_scale);
  CHECK(spec.parameters[0].lower == 0.0045);  // the quick fidelity's bounds
  CHECK(spec.experiments.size() == 1);  // only the heap: no measurement needs the pin
  CHECK(spec.budget == 15);             // 15 per searched parameter at the quick fidelity
  REQUIRE(spec.held.size() == 2);
  CHECK(spec.held[0].name == "sliding_friction");
  CHECK(spec.held[0].value == 0.5);  // repose_quick.json's value
  CHECK_THAT(spec.held[0].why, Catch::Contains("one heap angle determines one of friction and cohesion"));
  // No pin cof on the sheet: the rolling friction is held at the heap config's value.
  CHECK(spec.held[1].name == "rolling_friction");
  CHECK(spec.held[1].value == 0.1);
  CHECK(spec.held[1].keys.size() == 2);  // the heap's grain-grain and grain-plate pairs
  CHECK_THAT(spec.held[1].why, Catch::Contains("no pin friction coefficient"));
  // The held value is what the heap runs with.
  CHECK(experiment_config(spec, "repose", {0.01})["pairs"]["lhs1-lhs1"]["sliding_friction"] == 0.5);
  // A second angle buys the second parameter.
  json two = one_measurement_sheet(kHoverR);
  json bottom = kHoverR;
  bottom["name"] = "bottom";
  bottom["operator"] = "bottom_slope";
  two["measurements"].push_back(bottom);
  const JobSpec both = parse_calibration_input({calibration_job_from_sheet(parse_simulant_sheet(two), "standard"), ".", "two"});
  REQUIRE(both.parameters.size() == 2);
  REQUIRE(both.held.size() == 1);
  CHECK(both.held[0].name == "rolling_friction");
  CHECK(both.budget == 60);
  CHECK(both.parameters[1].lower == 0.0018);  // the standard fidelity's bounds
  const json& absent = job["_built_from_sheet"]["parameters_not_in_job"];
  REQUIRE(absent.size() == 1);
  CHECK(absent[0]["name"] == "wear_coefficient_m3_J");
  CHECK(spec.targets.size() == 1);
  CHECK(spec.targets[0].value == Approx(34.2667).epsilon(1e-4));
  CHECK(spec.targets[0].sigma == Approx(1.9140).epsilon(1e-3));  // the sample sd of the three readings

  // A pin mass change alone: nothing to search, the wear coefficient solved in closed form and the
  // regolith friction held at the pin config's value.
  json mass = {{"name", "R30"}, {"test", "pin_on_disc"}, {"operator", "mass_change"}, {"run", "R30"}, {"unit", "g"},
               {"value", -0.02}, {"sigma", 0.004}, {"source", "x"}};
  const JobSpec linear = parse_calibration_input({calibration_job_from_sheet(parse_simulant_sheet(one_measurement_sheet(mass)), "quick"), ".", "m"});
  REQUIRE(linear.parameters.size() == 1);
  CHECK(linear.parameters[0].linear);
  CHECK(linear.targets[0].field == "predicted_mass_change_g.R30");
  CHECK(linear.targets[0].depends_linearly_on == "wear_coefficient_m3_J");
  REQUIRE(linear.held.size() == 2);
  CHECK(linear.held[0].name == "sliding_friction");
  CHECK(linear.held[0].value == 0.1);  // pin_on_disc_quick.json's (the heap is not run)
  CHECK(linear.held[1].name == "rolling_friction");
  CHECK(linear.held[1].value == 0.3);  // pin_on_disc_quick.json's
  CHECK(linear.held[1].keys.size() == 3);
  // The lab record: the one run measured, the others null (not measured).
  const json lab = pin_lab(linear);
  CHECK(lab["measured_mass_change_g"]["R30"] == -0.02);
  CHECK(lab["measured_mass_change_g"]["R2"].is_null());
  CHECK(lab["simulant"] == "ONE-1");
}

TEST_CASE("a bad simulant sheet is refused naming the field", "[service][simulant]") {
  json s = one_measurement_sheet(kHoverR);
  s["sheet_format"] = "v0";
  require_refused(s, "sheet_format", "regocal-simulant-sheet/1");
  s = one_measurement_sheet(kHoverR);
  s["name"] = "bad/name";
  require_refused(s, "name", "letters, digits");

  json m = kHoverR;
  m["test"] = "shear_box";
  require_refused(one_measurement_sheet(m), "measurements[0].test", "known: pin_on_disc, repose_cylinder_lift");
  m = kHoverR;
  m["operator"] = "photo_tangent";
  require_refused(one_measurement_sheet(m), "measurements[0].operator", "known: bottom_slope, h_over_r, top_slope");
  m = kHoverR;
  m["unit"] = "rad";
  require_refused(one_measurement_sheet(m), "measurements[0].unit", "read in deg");
  m = kHoverR;
  m.erase("replicates");
  m["value"] = 34.0;
  require_refused(one_measurement_sheet(m), "measurements[0].sigma", "required with a single value");
  m["replicates"] = {1.0, 2.0};
  require_refused(one_measurement_sheet(m), "measurements[0].value", "exactly one of");
  m = kHoverR;
  m.erase("source");
  require_refused(one_measurement_sheet(m), "measurements[0].source", "");

  json mass = {{"name", "R45"}, {"test", "pin_on_disc"}, {"operator", "mass_change"}, {"run", "R45"}, {"unit", "g"},
               {"value", -0.02}, {"sigma", 0.004}, {"source", "x"}};
  require_refused(one_measurement_sheet(mass), "measurements[0].run", "its runs: R2, R6, R15, R30");
  json between = {{"name", "d"}, {"test", "pin_on_disc"}, {"operator", "mass_change_between_runs"}, {"runs", {"R2", "R30"}},
                  {"unit", "g"}, {"value", -0.02}, {"sigma", 0.004}, {"source", "x"}};
  require_refused(one_measurement_sheet(between), "measurements[0].runs", "consecutive");

  s = one_measurement_sheet(kHoverR);
  s["tests"]["pin_on_disc"]["conditions"]["disc_material"] = "titanium";
  require_refused(s, "tests.pin_on_disc.conditions.disc_material", "allowed steel_1.4404");
  s = one_measurement_sheet(kHoverR);
  s["tests"]["repose_cylinder_lift"]["conditions"]["tilt_deg"] = 3;
  require_refused(s, "tests.repose_cylinder_lift.conditions.tilt_deg", "known: cylinder_height_m, cylinder_inner_diameter_m, lift_speed_m_s");
  s = one_measurement_sheet(kHoverR);
  s["tests"]["pin_on_disc"]["run_distances_m"]["R45"] = 270;
  require_refused(s, "tests.pin_on_disc.run_distances_m.R45", "R2, R6, R15, R30");
  s = one_measurement_sheet(kHoverR);
  s["tests"].erase("repose_cylinder_lift");
  require_refused(s, "measurements[0].test", "no entry under 'tests'");
  s = one_measurement_sheet(kHoverR);
  s["bulk_density_kg_m3"] = -5;
  require_refused(s, "bulk_density_kg_m3", "");
  s = one_measurement_sheet(kHoverR);
  s["colour"] = "grey";
  require_refused(s, "colour", "");

  // Parsed, but a value a job needs is missing: refused when the job is built, naming it.
  s = one_measurement_sheet(kHoverR);
  s["dem_true_density_kg_m3"] = nullptr;
  CHECK_THROWS_WITH(calibration_job_from_sheet(parse_simulant_sheet(s), "quick"), Catch::Contains("dem_true_density_kg_m3"));

  // The MGS-1 template of docs/ marks what the user supplies; as shipped it is refused at its first gap.
  const json mgs1 = load_json_file(kRoot + "/docs/examples/mgs1_sheet_template.json");
  CHECK_THROWS_WITH(parse_simulant_sheet(mgs1), Catch::Contains("USER-SUPPLIED") || Catch::Contains("must be a number"));
}
