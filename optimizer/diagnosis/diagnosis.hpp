#pragma once
// Model-gap diagnosis of a calibrated base model: where the model misfits the lab (gap map), which
// physical effect of the library (optimizer/diagnosis/effects.hpp) explains the misfit (projected
// score test, absorbed fraction, full refit through calibrate() with the effect's parameters added,
// greedy forward selection), and what adding it buys on held-out targets (shrinkage).
// Every DEM run goes through the Evaluator (the CLI passes the db run cache).
//
// Spec (JSON, every error names its field, e.g. "targets.R2.covariates.sliding_distance_m"):
// {
//   "name": "LHS-1 gap", "simulant": "LHS-1",
//   "job": {calibration job spec, optimizer/job_spec.hpp} | "job_file": "lhs1_job.json",
//   "incumbent": {"mu_s": 0.52, ...},          // optional: absent = calibrate the base model first
//   "seeds": 5, "first_seed": 1,               // DEM seeds at every evaluated point (same for all variants)
//   "regolith_material": "lhs1",               // replaces "regolith" in the library's pair keys
//   "targets": {"R2": {"group": "pin mass", "replicates": 1, "covariates": {"sliding_distance_m": 12},
//                      "lab_operator": "bottom"}},
//   "effects": ["rolling_resistance", {"name": "cohesion", "experiments": ["repose"]}],  // default: all
//   "probes": [{"name": "apex angle", "experiment": "repose", "field": "angles_deg.top", "sigma": 1, "unit": "deg"}],
//   "holdouts": [{"name": "early wear from late", "fit": ["R15", "R30"], "predict": ["R2", "R6"]}],
//   "max_effects": 3, "max_refits": 4, "refit_budget": 60, "polish_steps": 4, "alpha": 0.05,
//   // max_refits: effects refitted for their score rank (and those tied with the last); every
//   // observation-level effect whose score test is significant is refitted beyond it (no DEM run
//   // at its values); 0 = no refit.
//   "refits": "calibration",                   // or "local" (below)
//   "polish_incumbent": false                  // true: a given incumbent is polished like a calibrated one
// }
// A job parameter with "solve": "linear" (Archard k) is searched like the others, but its DEM runs
// stay at the reference value and the fields of targets that "depends_linearly_on" it are scaled.
// Every fit (the base model and each refit) ends with a local polish on the real predictions
// (`polish_steps` Gauss-Newton steps from a finite-difference Jacobian, observation-effect
// parameters profiled exactly on the stored results): the surrogate's optimum alone can miss the
// likelihood optimum by several chi-square units, and a refit of a nested model must not end worse
// than its start (the current model with the new effect at its null). Cost per polished fit: one
// prediction (seeds x experiments runs) per DEM-level coordinate for the Jacobian plus one per
// step; 0 turns the polish off.
//
// `refits` chooses how the refits (effects, hold-outs) and the base polish are fitted:
// * "calibration" (default): each refit is a calibration (the Bayesian loop over the base and effect
//   parameters, DEM runs at every point it asks for) and then the polish above, whose Jacobian is
//   finite differences at the refit's start. A refit costs its budget plus the polish.
// * "local": no calibration and no new Jacobian. The DEM response is linearised at the incumbent
//   from the common-seed differences the score test already ran (stage 3: the base parameters, at
//   a step of 0.15 of their range; stage 4: each engine effect's amplitudes), and every fit is the
//   polish's bounded Gauss-Newton steps on that linear model (a chord method) within 0.15 of the
//   DEM-level coordinates, each step confirmed by one DEM prediction at the seeds. The step over
//   the coordinates that cost no DEM run (linear parameters, observation parameters) is evaluated
//   first, exactly, from the runs already made, and a chord step is taken only when its real
//   chi-square is below both the start's and that DEM-free step's (detail::choose_local_step):
//   otherwise the DEM-free step is taken and the DEM-costing coordinates stay frozen for that
//   fit, so that a refit does not buy one group's fit with another's. When it has refused a step at all three of its lengths
//   (1, 1/2, 1/4) in two fits (from two starts), the linear model's direction over the
//   DEM-costing coordinates is wrong at the chord's scale, and every later fit of the diagnosis
//   holds them (its polish takes only the DEM-free steps, its amplitude scan moves only the linear
//   parameters; the report names the fit where this began, `chord_held_from`): on the real heaps
//   nearly every such try was refused, at three predictions apiece. A refit first tries each new engine effect at 1/4,
//   1/2 and all of its range (four predictions). Observation-effect parameters are profiled
//   exactly on stored results, as in every fit. Effects tied with the last refit candidate are
//   refitted too (both methods). The standard errors are the Gauss-Newton ones of the linear model
//   on the fit's targets. It finds the optimum near the current model, which is where a nested
//   refit starts; a far optimum along a curved ridge that only a global search finds is what
//   "calibration" buys at its price (docs/diagnosis.md, "Local refits").
#include <atomic>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "engine/evaluator/evaluator.hpp"
#include "optimizer/diagnosis/effects.hpp"
#include "optimizer/job_spec.hpp"

namespace regocal {

struct DiagnosisTarget {
  std::string group;          // targets of one group are flagged together
  int replicates = 0;         // lab replicates behind the target's sigma; < 2 = attribution-weak
  std::map<std::string, double> covariates;
  std::string lab_operator;   // repose targets: the lab's read-out ("bottom", "top", ...)
  // The job target's "depends_linearly_on": its field is simulated at that parameter's reference
  // and scaled by value / reference before any observation term is added.
  std::string linear_parameter;
};

// A job parameter with "solve": "linear" (the Archard coefficient: wear mass = k W / H). The DEM
// runs at its reference value only, as in the calibration; the diagnosis still searches it (the
// observation terms must not be rescaled with it), and every value of it is served by the same runs.
struct LinearParameter {
  std::string name;
  double reference = 0.0;
  std::vector<ParameterKey> keys;
};

struct HoldoutSpec {
  std::string name;
  std::vector<std::string> fit, predict;  // target names
};

// Transfer hold-out: this data set's `predict` targets predicted with another data set's fitted
// model (e.g. LMS-1 from the LHS-1 diagnosis): the `parameters` listed take the source's values,
// the others keep this diagnosis's incumbent; once with the source's base model, once with its
// final model (base refit + its selected effects with their fitted values). The source is a
// diagnosis report (DiagnosisOptions::transfer_source, `regocal diagnose --transfer-from`).
struct TransferSpec {
  std::string name;
  std::vector<std::string> parameters;  // job parameter names taken from the source
  std::vector<std::string> predict;     // target names
};

struct ProbeSpec {
  TargetSpec target;  // value unused; sigma = the precision such a measurement would have
  DiagnosisTarget info;
};

struct DiagnosisSpec {
  std::string name, simulant;
  JobSpec job;                                // base model; linear parameters are searched here
  std::map<std::string, double> incumbent;    // empty = calibrate first
  std::vector<DiagnosisTarget> targets;       // one per job target, same order
  std::vector<Effect> effects;
  std::map<std::string, std::vector<std::string>> effect_experiments;  // engine effect -> experiments
  // Library effects with nothing to act on in this job, and each experiment an engine effect
  // leaves out, with the key its config lacks ("polydispersity on repose: its config sets no ...").
  std::vector<std::string> not_applicable;
  std::vector<ProbeSpec> probes;
  std::vector<HoldoutSpec> holdouts;
  std::vector<TransferSpec> transfers;
  std::vector<LinearParameter> linear;
  int seeds = 5;
  long first_seed = 1;
  int max_effects = 3, max_refits = 4, refit_budget = 0;
  int polish_steps = 4;  // local Gauss-Newton steps on the real predictions after each fit
  double alpha = 0.05;
  std::string refits = "calibration";  // or "local": fits linearised at the incumbent (header comment)
  // A given incumbent is the user's fixed point unless this is set: then it is only the start of
  // the base polish, as a calibrated one is (the engine twins start at their truth, engine_twin.hpp).
  bool polish_incumbent = false;
};

// `base_dir` resolves job_file and the job's config_file paths.
DiagnosisSpec parse_diagnosis_spec(const json& spec, const std::string& base_dir, const JobSpecOptions& options = {});

// Whether effect e changes job target `target`'s simulated value: an engine effect every target of
// the experiments it acts on (spec.effect_experiments), an observation effect the targets its term
// applies to (their field, covariates and lab operator).
bool effect_acts_on(const DiagnosisSpec& spec, const Effect& e, size_t target);
DiagnosisSpec load_diagnosis_spec(const std::string& path, const JobSpecOptions& options = {});

struct DiagnosisProgress {
  std::string stage;  // "base", "seeds", "jacobian", "refit", "scan", "polish", "holdout", "transfer"
  std::string message;
  int evaluations = 0, cached = 0;
  double elapsed_s = 0.0;  // wall seconds since the diagnosis started
  // The stage's DEM runs (configs: experiments x seeds per prediction) done and planned, where the
  // stage knows its plan (seeds, Jacobian, polish: an upper bound, its line search may stop early;
  // transfer); 0 planned in a calibration stage (base, refit, holdout), whose plan is its budget.
  int stage_runs_done = 0, stage_runs_planned = 0;
  // Estimated wall seconds left in this stage; < 0: not known yet. A planned stage: its runs left
  // at the mean wall time of the runs this diagnosis has simulated so far (a cached run costs ~0,
  // so with a warm cache it is an upper bound); a calibration stage: the calibration's own
  // estimate (its budget left at its time per evaluation so far).
  double stage_seconds_left = -1.0;
  bool stage_start = false;  // the first report of its stage (a terminal starts a new line)
};

struct DiagnosisOptions {
  int threads = 0;
  std::function<void(const DiagnosisProgress&)> progress;
  const std::atomic<bool>* cancel = nullptr;
  // The source report of the spec's transfers (to_json of another diagnosis); null: transfers are
  // reported as not run.
  const json* transfer_source = nullptr;
};

struct GapEntry {
  std::string name, experiment, field, unit, group;
  double measured = 0, simulated = 0;
  double sigma_measurement = 0, seed_sd = 0, sigma_seed = 0, sigma_surrogate = 0, sigma_total = 0;
  double z = 0;  // (measured - simulated) / sigma_total
  bool attribution_weak = false;
};

struct GroupFlag {
  std::string name;
  int targets = 0;
  double chi2 = 0, p_value = 1, max_abs_z = 0;
  bool flagged = false, attribution_weak = false;
};

struct Trend {
  std::string covariate, group;
  int points = 0;
  double slope = 0, stderr_ = 0, t = 0;  // slope of z per covariate unit
  bool flagged = false;
};

struct ConsistencyCheck {
  std::string parameter, unit;
  std::vector<std::string> experiments;
  std::vector<double> values, stderrs;  // separate linearised fits, physical units
  double chi2 = 0, p_value = 1;
  bool consistent = true;
};

struct GapMap {
  std::vector<GapEntry> entries;
  std::vector<GroupFlag> groups;
  double chi2 = 0, p_value = 1, group_threshold_p = 0;
  int dof = 0;
  bool misfit = false;  // global chi-square test rejects the model at alpha
  std::vector<Trend> trends;
  std::vector<ConsistencyCheck> consistency;
};

struct FittedValue {
  std::string name, unit;
  double value = 0, stderr_ = 0;
  bool at_bound = false;
};

// What one amplitude parameter of an effect moves: the score test's finite difference at the null
// (at the incumbent; an engine effect through DEM runs), so a user sees the effect's signature over
// the targets and probes, e.g. that rolling resistance lifts the bottom slope more than the apex.
struct EffectSensitivity {
  std::string parameter, unit;
  double step = 0;                          // the parameter's step from its null value, in `unit`
  std::vector<std::string> targets, units;  // job targets, then probes
  std::vector<double> shift;                // change of the prediction per target, in its unit
  std::vector<double> shift_sigma;          // the same in sigma_total of the target
};

struct EffectVerdict {
  std::string name, level;
  bool needs_dem_runs = false;
  double score = 0, p_value = 1, p_adjusted = 1;
  int dof = 0;
  double absorbed_fraction = 0;
  bool confounded = false;          // absorbed_fraction > 0.9
  std::string separating_experiment;
  bool significant = false, refitted = false, accepted = false;
  int step = 0;                     // greedy step at which it was accepted (1-based), 0 = not
  double delta_bic = std::numeric_limits<double>::quiet_NaN();
  double heldout_shrinkage = std::numeric_limits<double>::quiet_NaN();
  bool bic_ok = false, heldout_ok = false, groups_ok = false, bounds_ok = false;
  // Whether some hold-out predicts a target the effect acts on: one that predicts none cannot
  // test it (its shrinkage is the noise of the refit's other coordinates), so it is not counted.
  bool heldout_tested = false;
  std::string reason;               // one line: why accepted or not
  std::vector<FittedValue> fitted;  // effect parameters of the refit
  std::vector<EffectSensitivity> sensitivity;  // per amplitude parameter, at the null
};

struct HoldoutResult {
  std::string name;
  std::string kind = "leave-out";  // or "transfer" (from another data set's fitted model)
  std::vector<std::string> predict;
  double chi2_base = 0, chi2_effect = 0, shrinkage = 0;
  std::vector<double> rmse_before, rmse_after;  // per predicted target group unit: physical RMSE
  double rmse_before_all = 0, rmse_after_all = 0;  // over predicted targets, in each target's unit
  std::string unit;                                // common unit, or "mixed"
  std::string stopped;  // non-empty: not judged (a held-out refit's DEM run blew up, no transfer source); no numbers
  std::vector<FittedValue> transferred;  // transfer: the source values used (base model, then final model)
};

struct DiagnosisReport {
  std::string name, simulant;
  std::vector<FittedValue> incumbent;
  bool incumbent_calibrated = false;
  GapMap gap_map, gap_map_after;
  std::vector<EffectVerdict> effects;  // ranked by score p-value
  std::vector<std::string> distinguishability_names;
  std::vector<std::vector<double>> distinguishability;  // canonical correlation of projected signatures
  std::vector<std::string> selected;
  std::vector<FittedValue> final_parameters;
  double unattributed_fraction = 1.0;
  std::vector<HoldoutResult> holdouts;
  std::vector<std::string> not_applicable;
  int evaluations = 0, cached = 0;
  // Where the DEM evaluations went, stage by stage in the order the stages first ran (the stage
  // names of DiagnosisProgress; a stage that ran more than once is summed): requested, and of those
  // simulated (not served by a run cache).
  struct StageRuns {
    std::string stage;
    int requested = 0, simulated = 0;
  };
  std::vector<StageRuns> runs_by_stage;
  // How the refits were fitted (the spec's `refits`) and where their DEM-level Jacobians came from.
  std::string refits = "calibration", jacobians;
  // Local method: the fits whose polish had a chord step over the DEM-costing coordinates refused
  // at every length, and the one from which on those coordinates were held ("stage: fit", the
  // kChordRefusalsToHold-th such fit; empty when that never happened).
  int chord_refusals = 0;
  std::string chord_held_from;
};

DiagnosisReport diagnose(const DiagnosisSpec& spec, Evaluator& evaluator, const DiagnosisOptions& options = {});

// The spec's model at one point, as the diagnosis observes it: the mean over the spec's seeds
// (spec.seeds from spec.first_seed) and the seed-to-seed sd of every job target, then every probe,
// with linear parameters scaled and observation effects added. `theta`: the job's parameters in
// spec order; `effects`: effect name -> parameter values (every effect not named at its null).
// The engine twins generate their data with it (optimizer/diagnosis/engine_twin.hpp).
struct ModelPrediction {
  std::vector<double> mean, sd;
  int simulated = 0;  // DEM runs it simulated (not served by a cache)
  std::map<std::string, std::vector<json>> results;  // experiment -> stored result per seed
};
ModelPrediction predict_model(const DiagnosisSpec& spec, Evaluator& evaluator, const std::vector<double>& theta,
                              const std::map<std::string, std::vector<double>>& effects, const DiagnosisOptions& options = {});

// The same prediction with other observation effects, read off the stored results of `runs` (a
// prediction of the same spec, whose engine effects it keeps): no DEM run. `effects` names only
// observation effects (ConfigError otherwise); those of `runs` are replaced, not added to.
ModelPrediction observe_model(const DiagnosisSpec& spec, const ModelPrediction& runs,
                              const std::map<std::string, std::vector<double>>& effects);

json to_json(const DiagnosisReport& report);

}  // namespace regocal
