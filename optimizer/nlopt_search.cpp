#include "optimizer/nlopt_search.hpp"

#include <exception>

namespace regocal {

namespace {

double call_objective(const std::vector<double>& x, std::vector<double>& grad, void* data) {
  return (*static_cast<const NloptObjective*>(data))(x, grad);
}

}  // namespace

NloptSearch unit_box_search(nlopt::algorithm algorithm, size_t dimension) {
  NloptSearch search;
  search.algorithm = algorithm;
  search.lower.assign(dimension, 0.0);
  search.upper.assign(dimension, 1.0);
  return search;
}

NloptOutcome run_nlopt(const NloptSearch& search, const NloptObjective& objective, std::vector<double>& x) {
  nlopt::opt opt(search.algorithm, static_cast<unsigned>(x.size()));
  opt.set_lower_bounds(search.lower);
  opt.set_upper_bounds(search.upper);
  // NLopt keeps the pointer only for the duration of optimize(), which runs inside this function.
  void* data = const_cast<NloptObjective*>(&objective);
  if (search.maximise) opt.set_max_objective(call_objective, data);
  else opt.set_min_objective(call_objective, data);
  if (search.max_evaluations > 0) opt.set_maxeval(search.max_evaluations);
  if (search.xtol_abs) opt.set_xtol_abs(*search.xtol_abs);
  if (search.ftol_rel) opt.set_ftol_rel(*search.ftol_rel);
  if (search.ftol_abs) opt.set_ftol_abs(*search.ftol_abs);
  if (search.initial_step) opt.set_initial_step(*search.initial_step);
  if (search.stop_value) opt.set_stopval(*search.stop_value);
  NloptOutcome out;
  try {
    opt.optimize(x, out.value);
    return out;
  } catch (const nlopt::roundoff_limited&) {
  } catch (const nlopt::forced_stop&) {
  } catch (const std::exception&) {
    if (search.early_stop == NloptEarlyStop::roundoff_or_forced) throw;
  }
  out.stopped_early = true;
  if (search.reevaluate_after_stop) {
    std::vector<double> no_gradient;
    out.value = objective(x, no_gradient);
  }
  return out;
}

}  // namespace regocal
