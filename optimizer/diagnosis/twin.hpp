#pragma once
// Twin harness: synthetic measurement sets with a hidden effect of the library (or none, or an
// effect missing from the library) at magnitudes that move the targets by m measurement sigma
// (RMS over the targets the effect moves of |shift| / sigma = m), measurement noise added, diagnosed with the base model.
// The right verdict is the hidden effect; for the null and missing-effect twins it is
// 'unattributed'. The evaluator is the reduced lab model (optimizer/diagnosis/reduced_lab.hpp),
// with its stylised coefficients or those fitted to the DEM's own heaps (TwinOptions::coefficients):
// the engine's repose/pin_on_disc are too slow for hundreds of diagnoses on a shared machine.
#include <functional>
#include <string>
#include <vector>

#include "optimizer/diagnosis/diagnosis.hpp"

namespace regocal {

struct TwinCase {
  std::string truth;        // effect name, "none" or "missing"
  double magnitude = 0;     // requested, in noise sigma
  double achieved = 0;      // reached (less when the prior range ends first): RMS shift / sigma over the moved targets
  double peak = 0;          // the largest single-target shift / sigma
  int replicate = 0;
  std::string verdict;      // first accepted effect, or "unattributed"
  std::vector<std::string> selected;
  bool gap_flagged = false; // global chi-square test rejected the base model
  double top_score_p = 1;   // adjusted p-value of the truth's score test (NaN for none/missing)
  int simulated = 0;        // evaluations of the (reduced) model its diagnosis ran, cache hits not counted
};

struct TwinOptions {
  std::vector<double> magnitudes = {1, 2, 4};
  int replicates = 1;  // noise realisations per (effect, magnitude)
  unsigned long seed = 11;
  int threads = 1;
  std::string coefficients = "stylised";  // the reduced model's set: "stylised" or "engine" (reduced_lab.hpp)
  std::string refits = "calibration";     // the diagnoses' refit method (DiagnosisSpec::refits)
  std::function<void(const TwinCase&, int done, int total)> progress;
};

struct TwinReport {
  std::string evaluator;
  std::string coefficients;  // the reduced model's set (TwinOptions::coefficients)
  std::string refits;        // TwinOptions::refits
  std::vector<TwinCase> cases;
  std::vector<std::string> truth_labels, verdict_labels;
  std::vector<std::vector<double>> confusion;  // counts [truth][verdict]
  std::vector<std::pair<double, double>> recall;  // magnitude -> recall over library-effect twins
  double false_flag_rate = 0;         // null twins with an accepted effect
  double wrong_attribution_rate = 0;  // effect/missing twins with an accepted effect that is not the truth
  int data_simulated = 0;             // model runs made to generate the data sets (engine twins; 0 otherwise)
};

// Fills a report's confusion matrix (truth labels: `truths`, then "none" and "missing"; verdict
// labels: `verdicts`, then "unattributed"), its recall at each of `magnitudes` over the twins whose
// truth is a library effect, its false-flag rate (null twins with an accepted effect) and its
// wrong-attribution rate (effect and missing twins with an accepted effect that is not the truth).
void summarise_twin_cases(TwinReport& report, const std::vector<std::string>& truths, const std::vector<std::string>& verdicts,
                          const std::vector<double>& magnitudes);

// A target beyond the twin's own (a candidate lab measurement, twin_design.hpp).
struct TwinExtraTarget {
  std::string name, experiment, field, unit;
  double sigma = 1;
  std::string group;
  int replicates = 0;
  std::string lab_operator;  // "" = none
};

// The diagnosis spec (JSON) of one twin: measured values = truth + noise; also used by the tests.
// `coefficients`: the reduced model's set the data are generated and diagnosed with.
json twin_diagnosis_spec(const std::string& hidden, double magnitude, unsigned long noise_seed, double* achieved = nullptr,
                         double* peak = nullptr, const std::string& coefficients = "stylised");
// The same spec with the noise-free truth as measured values: its base-model chi-square at the
// optimum is the noncentrality lambda of the twin (the part of the hidden effect's signal the base
// parameters cannot absorb), which bounds the power of any test at that magnitude.
// `extra`: targets added after the twin's own; the effect's size is still the one that moves the
// twin's own targets by `magnitude` sigma RMS.
json twin_noise_free_spec(const std::string& hidden, double magnitude, const std::string& coefficients = "stylised",
                          const std::vector<TwinExtraTarget>& extra = {});
TwinCase run_twin_case(const std::string& hidden, double magnitude, unsigned long noise_seed, int threads = 1,
                       const std::string& coefficients = "stylised", const std::string& refits = "calibration");
TwinReport run_twin_matrix(const TwinOptions& options);
// A twin's verdict from its diagnosis: the first selected effect (or "unattributed"), the gap flag,
// the model runs simulated and the adjusted score p-value of the truth (c.truth must be set).
void record_verdict(TwinCase& c, const DiagnosisReport& report);
json to_json(const TwinReport& report);

}  // namespace regocal
