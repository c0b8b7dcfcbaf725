#pragma once
// Which lab measurement is worth taking next (issue #15, item 4; `regocal design`).
//
// For a twin data set without noise (twin.hpp), the base model's chi-square at its optimum is the
// noncentrality lambda of the hidden effect: the part of its signal that the base parameters (sliding
// friction, pin friction, the wear coefficient) cannot absorb. The chi-square gain of the best refit
// with the effect is then ~ noncentral chi-square(k, lambda), k the effect's parameter count, and the
// diagnosis accepts an effect when the gain passes 6 + k ln n (delta BIC >= 6, n targets). So
//   recall ceiling(effect) = P(chi2_k(lambda) > 6 + k ln n),
// a bound on the recall of that cell whatever the optimizer does (docs/diagnosis.md, "Why cells are
// missed"). A candidate measurement is one more target; adding it to the design changes lambda for
// the effects that move it more than the base parameters can follow. The ranking evaluates every
// candidate at the same physical effect sizes (those that give `magnitude` sigma RMS on the base
// design, so a precise new target does not shrink the effect it is asked to detect) and sorts the
// candidates by the mean recall ceiling over the library's effects.
#include <map>
#include <string>
#include <vector>

#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/diagnosis/twin.hpp"

namespace regocal {

// The reference the twin tests and the design ranking share: the reduced model evaluated directly
// (no seed scatter, no surrogate), its chi-square minimised by multistart BOBYQA over the unit
// coordinates of the base parameters and, optionally, one effect's parameters.
struct TwinExactFit {
  DiagnosisSpec spec;
  const ReducedReposeCoefficients& coefficients;
  std::vector<double> measured, sigma;

  explicit TwinExactFit(const json& twin_spec);
  // sigma_total of the diagnosis: measurement sigma and the reduced model's seed scatter (the
  // set's per read-out; 0.005 cof, 2 % of wear) over the spec's seeds (5).
  void model_sigma();
  std::vector<double> model(const std::vector<double>& theta, const Effect* eff, const std::vector<double>& p) const;
  const Effect* effect(const std::string& name) const;
  // Minimum chi-square of the base model (+ the effect when given).
  double best_chi2(const Effect* eff) const;
};

// P(X > threshold) for X ~ noncentral chi-square with `dof` degrees of freedom and noncentrality
// lambda (Poisson mixture of central chi-squares; dof 1 and 2 are the ones the library needs).
double noncentral_chi2_survival(double threshold, int dof, double lambda);

// A measurement the lab could add to the twin design: one more target.
struct CandidateMeasurement {
  std::string name, description;
  TwinExtraTarget target;
};

// The built-in candidates: tighter replicates of what the design reads (h/r, apex, poured packing),
// the bottom slope read by the model itself, a box_settle packing to 0.002 and to 0.001.
std::vector<CandidateMeasurement> candidate_measurements();

struct DesignEffect {
  std::string effect;
  int dof = 1;
  double lambda = 0, threshold = 0, recall_ceiling = 0;
};

struct DesignRow {
  std::string name, description;  // "(current design)" for the baseline row
  std::vector<DesignEffect> effects;
  double mean_recall_ceiling = 0;
  double gain = 0;  // over the current design
};

struct DesignRanking {
  std::string coefficients;
  double magnitude = 2;
  DesignRow baseline;
  std::vector<DesignRow> candidates;  // best first
};

// `coefficients`: the reduced model's set ("stylised" or "engine").
DesignRanking rank_measurements(const std::string& coefficients, double magnitude = 2.0,
                                const std::vector<CandidateMeasurement>& candidates = candidate_measurements());
json to_json(const DesignRanking& ranking);

}  // namespace regocal
