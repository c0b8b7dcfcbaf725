#pragma once
// One NLopt search on a box: the set-up every search of the optimizer repeats (algorithm, bounds,
// objective, stopping rules) and its one way of ending early. NLopt's C++ wrapper reports a search
// that stopped short by throwing: roundoff_limited near a flat optimum, forced_stop, or "nlopt
// failure" when the objective itself threw. The point reached is then still in x, inside the box.
#include <nlopt.hpp>

#include <functional>
#include <optional>
#include <vector>

namespace regocal {

// f(x, grad): grad is empty for derivative-free algorithms and must be filled otherwise.
using NloptObjective = std::function<double(const std::vector<double>& x, std::vector<double>& grad)>;

// Which early stops end the search at the point reached instead of propagating.
enum class NloptEarlyStop {
  // Every exception: the surrogate searches, whose cheap objective has nothing to report.
  any,
  // Only NLopt's roundoff and forced stops: a failure inside the objective (a DEM run that blew up,
  // rethrown by NLopt as "nlopt failure") propagates to the caller (the baseline on the DEM).
  roundoff_or_forced,
};

struct NloptSearch {
  nlopt::algorithm algorithm = nlopt::LN_BOBYQA;
  std::vector<double> lower, upper;  // one bound per coordinate
  bool maximise = false;
  int max_evaluations = 0;  // objective calls; 0 = no limit
  std::optional<double> xtol_abs, ftol_rel, ftol_abs, initial_step, stop_value;  // unset: NLopt's default
  NloptEarlyStop early_stop = NloptEarlyStop::any;
  // After an early stop, the value NLopt leaves belongs to its best point, not necessarily to x:
  // true evaluates the objective once more at x (without a gradient). False where the caller does
  // not use the value, or where an evaluation costs a DEM run.
  bool reevaluate_after_stop = false;
};

struct NloptOutcome {
  double value = 0.0;  // the objective at x (see reevaluate_after_stop)
  bool stopped_early = false;
};

// A search of `algorithm` over the unit box [0, 1]^dimension (the optimizer's search space).
NloptSearch unit_box_search(nlopt::algorithm algorithm, size_t dimension);

// Runs the search from x; x is moved to the point reached.
NloptOutcome run_nlopt(const NloptSearch& search, const NloptObjective& objective, std::vector<double>& x);

}  // namespace regocal
