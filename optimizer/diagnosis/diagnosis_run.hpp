#pragma once
// The state and stages of one diagnosis run (diagnose() in diagnosis.hpp). Private to
// optimizer/diagnosis/: the stages live in diagnosis.cpp (1-5: incumbent, seeds and gap map,
// Jacobians, signatures, verdicts), diagnosis_selection.cpp (6: greedy forward selection) and
// diagnosis_transfer.cpp (7-8: held-out and transfer shrinkage); the numerics every stage uses
// (predictions, whitening, refits, polish) in diagnosis_fit.cpp, the gap map in diagnosis_gap_map.cpp.
#include <Eigen/Dense>
#include <chrono>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "optimizer/calibration.hpp"
#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/effect_layer.hpp"
#include "optimizer/diagnosis/gap_statistics.hpp"

namespace regocal::detail {

constexpr double kGroupAlpha = 0.0027;  // two-sided 3-sigma level, Bonferroni-divided by the group count
constexpr double kConfounded = 0.9;     // absorbed fraction above which an effect is confounded on this data
// The local refit method (DiagnosisSpec::refits): its base Jacobian's finite-difference step and
// the trust radius of its Gauss-Newton steps, in unit coordinates of the DEM-level parameters. The
// step of the calibration method's Jacobian (0.05) is of the order of the seed noise on a 5-seed
// heap (a 0.05 step of sliding friction moves h/r ~0.5 deg, the 5-seed mean's sd ~0.6 deg): its
// derivative then is mostly noise, which a chord method would follow to the bounds of the box.
constexpr double kLocalJacobianStep = 0.15;
constexpr double kLocalTrust = 0.15;
// The local method holds the DEM-costing coordinates of every later fit once the DEM has refused the
// chord's step at every length (1, 1/2, 1/4) in this many fits. One refusal can mean only that the
// start is already the optimum at the chord's resolution (a calibrated incumbent); a second, from
// another start, that the chord's direction is wrong there. On the LHS-1 quick real data 13 of
// 14 polishes were refused so, at three predictions (30 DEM runs) apiece.
constexpr int kChordRefusalsToHold = 2;

// A fitted value at a bound of its prior: its unit coordinate within 1e-6 of 0 or 1 (the
// acceptance's bound rule reads it; such a fit's optimum may lie outside the range).
inline bool at_unit_bound(double u) { return u <= 1e-6 || u >= 1.0 - 1e-6; }

using Results = std::map<std::string, std::vector<json>>;  // experiment -> stored result per seed

struct Prediction {
  Eigen::VectorXd mean, sd;  // over seeds, per target (job + probe targets)
  Results results;
};

struct FitOutcome {
  std::vector<double> theta;
  EffectValues effects;
  std::vector<FittedValue> effect_fits, base_fits;
  Prediction prediction;
  Eigen::VectorXd z;
  double chi2 = 0;
};

// An observation-effect parameter (profiled on stored results, no DEM run): parameter k of `effect`.
struct ObsSlot {
  std::string effect;
  size_t k;
  const EffectParameter* p;
};

// An effect's signature at the incumbent and its projected score test.
struct Signature {
  Eigen::MatrixXd J;  // d(whitened prediction) / d(unit amplitude), all rows (targets + probes)
  ScoreTest test;
  std::vector<double> shape_values;
  std::vector<size_t> amplitudes;         // the effect parameters of J's columns
  std::vector<double> unit_steps, steps;  // their finite-difference steps: unit coordinates, physical
};

// The coordinates of a polished fit and the Jacobian of its whitened residuals there, in unit
// coordinates: the DEM-level ones (base parameters, engine-effect parameters) first, then the
// observation-effect parameters.
struct FitJacobian {
  struct Coordinate {
    int base;            // index of a base parameter, or -1 for parameter k of `effect`
    std::string effect;
    size_t k;
  };
  std::vector<Coordinate> coordinates;
  Eigen::MatrixXd A;  // d residual / d unit coordinate; rows: the fit's targets
};

// Per column of a whitened Jacobian J, the Gauss-Newton variance of that coordinate, diag (J'J)^-1;
// infinite for a coordinate with a share of a direction J does not constrain (an eigenvalue of J'J
// below 1e-10 of the largest).
Eigen::VectorXd gauss_newton_unit_variances(const Eigen::MatrixXd& J);

// The standard error in physical units of a unit-coordinate variance, through the local slope of
// the map from unit coordinates to the parameter (`from_unit`) at u0.
double physical_stderr(double unit_variance, double u0, const std::function<double(double)>& from_unit);

// Which step one iteration of a local polish takes (diagnosis_fit.cpp). chord(t) and dem_free(t)
// return the chi-square after the chord step and after the DEM-free step (the linear and
// observation coordinates alone, exact from runs already made) at length t; each length is tried
// in the order 1, 1/2, 1/4, a chord length costing a prediction. The DEM-free step's first length
// below the start sets the bar: the chord must beat it, not only the start, since a chord step
// that also moves the DEM-costing coordinates can buy one group's fit with another's (LMS-1's
// embedding refit moved sliding friction and worsened the heap by more than 1 sigma for a pin-mass
// gain the DEM-free step gives alone). Without dem_free (a held fit) the bar is the start.
struct LocalStep {
  enum Kind { kNone, kChord, kDemFree } kind = kNone;
  double length = 0;  // of the step taken
  double chi2 = 0;    // after it (the start's when kNone)
};
LocalStep choose_local_step(double chi2_start, const std::function<double(double)>& chord, const std::function<double(double)>& dem_free);

// Stage 6's candidates for a refit (indices into rep.effects, best score first): the top
// `max_refits` by score p-value, and any tied with the last of them; every other effect gets the
// reason it is not refitted (diagnosis_selection.cpp).
std::vector<size_t> refit_candidates(DiagnosisReport& rep, int max_refits);

// The current model of the greedy selection and what its acceptance needs.
struct Selection {
  std::vector<std::string> current;  // accepted effects, in order
  double chi2 = 0;                   // of the current model over all targets
  int parameters = 0;                // base parameters + accepted effect parameters
  Eigen::VectorXd z;                 // its whitened residuals
  std::vector<FittedValue> final_parameters;
  // Held-out fits of the current model (recomputed after each acceptance); a held-out refit that
  // blew up leaves NaN and its message.
  std::map<std::string, double> holdout_chi2;
  std::map<std::string, std::string> holdout_stopped;
};

class Diagnosis {
 public:
  Diagnosis(const DiagnosisSpec& spec, Evaluator& evaluator, const DiagnosisOptions& options);

  DiagnosisReport run();
  // One prediction at (theta, values), nothing else run (predict_model in diagnosis.hpp).
  ModelPrediction prediction_at(const std::vector<double>& theta, const EffectValues& values);
  // The prediction of `runs`' stored results with observation effects `values` (observe_model).
  ModelPrediction observed(const ModelPrediction& runs, const EffectValues& values) const;

 private:
  // A point of a fit: base parameters, effect values, its prediction and chi-square over the fit rows.
  struct Point {
    std::vector<double> theta;
    EffectValues values;
    Prediction pred;
    double chi2 = 0;
  };

  // Stages of run(), in order (diagnosis.cpp).
  void find_incumbent(DiagnosisReport& rep);
  void seed_incumbent();
  void polish_base(const DiagnosisReport& rep);
  void finish_incumbent(DiagnosisReport& rep);
  void set_seed_scatter(const Prediction& p);
  void base_jacobian();
  void whiten_base_jacobian();
  void incumbent_stderrs(DiagnosisReport& rep) const;
  void consistency_checks(DiagnosisReport& rep) const;
  Signature signature_of(const Effect& eff);
  void effect_signatures();
  EffectVerdict verdict_of(size_t e) const;
  void distinguishability(DiagnosisReport& rep) const;
  // Stage 6 (diagnosis_selection.cpp).
  void select_effects(DiagnosisReport& rep);
  // Refits the current model plus the candidate and judges it; true when it passes every criterion.
  bool try_candidate(EffectVerdict& v, Selection& s, FitOutcome& fit);
  bool groups_ok(const Eigen::VectorXd& z_before, const Eigen::VectorXd& z_after, std::string& worse) const;
  void judge_heldout(EffectVerdict& v, Selection& s, const std::vector<std::string>& with, std::string& heldout_stopped);
  void accept(EffectVerdict& v, int step, const FitOutcome& fit, Selection& s);
  // Stages 7-8 (diagnosis_transfer.cpp).
  double holdout_chi2(const std::vector<std::string>& effects, const HoldoutSpec& h, Eigen::VectorXd* mean, std::string* stopped = nullptr);
  HoldoutResult holdout(const HoldoutSpec& h, const std::vector<std::string>& selected);
  HoldoutResult transfer(const TransferSpec& t, const std::vector<double>& theta);
  // Absolute errors per predicted target and their RMSE (physical units), base against effect model.
  void summarise_errors(HoldoutResult& hr, const std::vector<size_t>& rows, const Eigen::VectorXd& mb, const Eigen::VectorXd& me) const;

  // Numerics (diagnosis_fit.cpp).
  static std::vector<ObsTarget> obs_targets(const DiagnosisSpec& spec);
  // Starts a stage of `predictions` planned DEM predictions (0: a calibration stage) and reports it.
  void progress(const std::string& stage, const std::string& message, int predictions = 0);
  // Reports the current stage again (after each prediction, and from inside its calibrations).
  void report_stage(double calibration_seconds_left = -1.0, bool stage_start = false);
  json diag_block(const std::string& id, const EffectValues& values) const;
  // Without a DEM check; their progress goes out as the current stage's (report_stage).
  CalibrationOptions calibration_options();
  // DEM means over the seeds (same seeds for every variant: common random numbers).
  Prediction predict(const std::vector<double>& theta, const EffectValues& values);
  // Target values (job targets then probes) from stored results, for other observation effects.
  // `results`: experiment -> stored result per seed (a Prediction's, or observe_model's runs).
  Eigen::VectorXd observe_all(const Results& results, const EffectValues& values, Eigen::VectorXd* sd = nullptr) const;
  Eigen::VectorXd sigma_total(size_t rows) const;
  Eigen::VectorXd whiten(const Eigen::VectorXd& mean) const;
  Eigen::VectorXd residual(const Prediction& p, const EffectValues& values, const std::vector<size_t>& rows) const;
  std::vector<ObsSlot> obs_slots(const std::vector<std::string>& effects) const;
  void profile_observation(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows) const;
  // `jacobian`: where a caller wants the fit's Jacobian at the polished point (local refits' errors).
  void polish(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows, FitJacobian* jacobian = nullptr);
  // The stored common-seed column of a DEM-level coordinate over `rows`, as d residual / d unit
  // coordinate (stage 3 for a base parameter, stage 4 for an engine effect's amplitude); empty when
  // there is none yet (the polish then takes finite differences).
  Eigen::VectorXd stored_column(int base, const std::string& effect, size_t k, const std::vector<size_t>& rows) const;
  bool local_refits() const { return spec_.refits == "local"; }
  // Base parameter `base` is one of the spec's linear parameters (its runs stay at the reference).
  bool is_linear(int base) const;
  // A refit by the "local" method (diagnosis.hpp): the polish from the current model (or the
  // incumbent, when the current model is not nested in `effects`) on the stored Jacobians.
  FitOutcome local_refit(const std::vector<std::string>& effects, const std::vector<size_t>& fit_targets);
  // A local refit's engine effects still at their null, tried at larger amplitudes (diagnosis_fit.cpp).
  void scan_new_amplitudes(Point& q, const std::vector<std::string>& effects, const std::vector<size_t>& rows);
  FitOutcome refit(const std::vector<std::string>& effects, const std::vector<size_t>& fit_targets, const std::string& stage);
  std::vector<size_t> indices(const std::vector<std::string>& names) const;
  double chi2_of(const Eigen::VectorXd& z, const std::vector<size_t>& rows) const;
  std::vector<size_t> all_targets() const;
  // The gap map of a prediction with dof_params fitted parameters (diagnosis_gap_map.cpp).
  GapMap gap_map(const Prediction& p, int dof_params) const;

  const DiagnosisSpec& spec_;
  const DiagnosisOptions& options_;
  EffectLayer layer_;
  size_t n_ = 0;      // job targets
  size_t m_ = 0;      // job targets + probes
  int searched_ = 0;  // base parameters
  Eigen::VectorXd measured_, sigma_meas_, seed_sd_, sigma_sur_, sig_;
  std::vector<long> seeds_;
  // The incumbent and what stages 2-5 measured there.
  std::vector<double> theta_;
  Prediction base_;
  Eigen::VectorXd sig_all_;  // sigma_total of every row (targets + probes)
  Eigen::VectorXd z_;        // whitened residuals of the base model
  Eigen::MatrixXd jt_raw_;   // base-parameter Jacobian, d prediction / d unit coordinate (all rows)
  Eigen::MatrixXd jt_;       // the same whitened by sig_all_
  std::vector<Signature> sigs_;
  // The current model of the greedy selection (the warm start of every refit: the new effect at its null).
  std::vector<double> cur_theta_;
  EffectValues cur_values_;
  Prediction cur_pred_;
  // Progress (report_stage): the current stage, its calibration's state (detail), its plan in DEM
  // runs and where the layer's counts stood at its start; wall seconds spent in predictions that
  // simulated something, and their runs.
  struct StagePlan {
    std::string stage, message, detail;
    int runs_planned = 0, evaluations_at_start = 0;
  };
  StagePlan stage_;
  // The layer's counts attributed to a stage so far (count_stage_runs): requested, cached.
  void count_stage_runs();
  std::vector<DiagnosisReport::StageRuns> runs_by_stage_;
  int counted_evaluations_ = 0, counted_cached_ = 0;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  double simulated_s_ = 0.0;
  int simulated_runs_ = 0;
  // Local method: the fits whose chord step the DEM refused at every length (polish), and the one
  // from which on the DEM-costing coordinates are held in every fit (DiagnosisReport::chord_held_from).
  int chord_refusals_ = 0;
  std::string chord_held_from_;
};

}  // namespace regocal::detail
