// Stage 6 of a diagnosis: greedy forward selection of effects by full refits of the candidates,
// each judged on delta BIC, bounds, groups and held-out shrinkage.
#include <algorithm>
#include <cmath>
#include <limits>

#include "optimizer/diagnosis/diagnosis_run.hpp"

namespace regocal::detail {

namespace {

// An effect is accepted only when its refit gains at least this much BIC: "strong" evidence on
// Kass & Raftery's scale (delta BIC 6-10).
constexpr double kMinDeltaBic = 6.0;

}  // namespace

// Candidates for the full refit: the top `max_refits` by score p-value, those tied with the last,
// and every observation-level effect whose score test is significant. The score test is
// linearised at the incumbent; when the base model is rejected (global chi-square or a flagged
// group) a nonlinear base model may have absorbed the effect by moving its parameters far
// (sliding friction up the flat end of the repose law, for rolling resistance), so the top
// candidates are refitted even without a significant score. `max_refits` bounds the DEM cost: an
// engine effect's refit runs the DEM at new amplitudes. An observation effect's values need no DEM
// run (they are profiled on the stored results; its refit pays only for the base parameters'
// steps, none once the chord hold is on), so a flagged one is not left out for the cap; max_refits
// 0 still means no refit at all. (On LHS-1 the heap-reading effect, repose_operator, adjusted p
// 0.002, ranked below four ties and was never refitted: the question whether the 6 deg between the
// bottom reading and h/r is the reading or rolling resistance lacked the one refit that answers it.)
// Acceptance stays with the refit criteria (delta BIC, held-out shrinkage, groups, bounds). The
// others get their reason here.
std::vector<size_t> refit_candidates(DiagnosisReport& rep, int max_refits) {
  std::vector<size_t> order(rep.effects.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (rep.effects[a].p_value != rep.effects[b].p_value) return rep.effects[a].p_value < rep.effects[b].p_value;
    return rep.effects[a].score > rep.effects[b].score;
  });
  bool any_flag = rep.gap_map.misfit;
  for (const auto& g : rep.gap_map.groups) any_flag = any_flag || g.flagged;
  bool any_significant = false;
  for (const auto& v : rep.effects) any_significant = any_significant || v.significant;
  const bool screen_all = any_flag || any_significant;
  // Effects whose score ties with the last candidate's are refitted too: a tie means their projected
  // signatures are the same direction on this data (on the quick real-data designs four effects
  // share the one direction the base parameters leave), which only their refits tell apart, so
  // taking the first of them in library order would decide by name.
  // The cap and the ties count the candidates taken for their rank only: a flagged observation
  // effect taken beyond the cap changes neither which engine effects are refitted nor what ties.
  std::vector<size_t> candidates;
  int ranked = 0;
  const EffectVerdict* last_ranked = nullptr;
  auto ties_last = [&](const EffectVerdict& v) {
    return last_ranked && std::abs(v.score - last_ranked->score) <= 1e-9 * std::max(1.0, std::abs(last_ranked->score)) &&
           v.dof == last_ranked->dof;
  };
  for (size_t i : order) {
    const EffectVerdict& v = rep.effects[i];
    const bool eligible = v.dof > 0 && (v.significant || screen_all);
    if (eligible && (ranked < max_refits || (max_refits > 0 && ties_last(v)))) {
      candidates.push_back(i);
      ++ranked;
      last_ranked = &v;
    } else if (max_refits > 0 && v.dof > 0 && v.significant && !v.needs_dem_runs) {
      candidates.push_back(i);
    } else {
      rep.effects[i].reason = !screen_all ? "score test not significant (adjusted p " + std::to_string(v.p_adjusted) + ") and the base model is not rejected"
                              : v.dof == 0 ? "absorbed entirely by the base parameters on this data (no score degrees of freedom)"
                                           : "not among the top " + std::to_string(max_refits) + " score candidates (adjusted p " + std::to_string(v.p_adjusted) + ")";
    }
  }
  return candidates;
}

void Diagnosis::select_effects(DiagnosisReport& rep) {
  const std::vector<size_t> candidates = refit_candidates(rep, spec_.max_refits);
  Selection s;
  s.chi2 = z_.squaredNorm();
  s.parameters = searched_;
  s.z = z_;
  s.final_parameters = rep.incumbent;
  cur_theta_ = theta_;
  cur_values_.clear();
  cur_pred_ = base_;
  for (int step = 1; step <= spec_.max_effects; ++step) {
    int best = -1;
    FitOutcome best_fit;
    double best_dbic = -1e300;
    for (size_t c : candidates) {
      EffectVerdict& v = rep.effects[c];
      if (std::find(s.current.begin(), s.current.end(), v.name) != s.current.end()) continue;
      FitOutcome f;
      const bool pass = try_candidate(v, s, f);
      if (pass && v.delta_bic > best_dbic) best = static_cast<int>(c), best_dbic = v.delta_bic, best_fit = f;
    }
    if (best < 0) break;
    accept(rep.effects[static_cast<size_t>(best)], step, best_fit, s);
  }
  rep.selected = s.current;
  rep.final_parameters = s.final_parameters;
  rep.gap_map_after = gap_map(cur_pred_, s.parameters);
  const double nu0 = std::max(1, static_cast<int>(n_) - searched_), nu1 = std::max(1, static_cast<int>(n_) - s.parameters);
  const double excess0 = z_.squaredNorm() - nu0;
  rep.unattributed_fraction = excess0 > 0 ? std::clamp(std::max(s.chi2 - nu1, 0.0) / excess0, 0.0, 1.0) : 0.0;
}

bool Diagnosis::try_candidate(EffectVerdict& v, Selection& s, FitOutcome& f) {
  std::vector<std::string> with = s.current;
  with.push_back(v.name);
  // A DEM run of the refit that blows up stops that run with its message (never a silent
  // result); the diagnosis then records the effect as not refittable and goes on with the
  // other candidates instead of losing every evaluation so far. A cancellation still stops all.
  try {
    f = refit(with, all_targets(), "refit");
  } catch (const SimulationError& e) {
    if (options_.cancel && options_.cancel->load()) throw;
    v.refitted = true;
    v.accepted = false;
    v.reason = std::string("refit stopped: ") + e.what();
    return false;
  }
  v.refitted = true;
  v.fitted.clear();
  for (const auto& fv : f.effect_fits) if (fv.name.rfind(v.name + ".", 0) == 0) v.fitted.push_back(fv);
  const double log_n = std::log(static_cast<double>(n_));
  const int k_new = s.parameters + static_cast<int>(layer_.effect(v.name)->parameters.size());
  v.delta_bic = (s.chi2 + s.parameters * log_n) - (f.chi2 + k_new * log_n);
  v.bic_ok = v.delta_bic >= kMinDeltaBic;
  v.bounds_ok = true;
  for (const auto& fv : v.fitted) v.bounds_ok = v.bounds_ok && !fv.at_bound;
  std::string worse, heldout_stopped;
  v.groups_ok = groups_ok(s.z, f.z, worse);
  v.heldout_ok = true;
  if (v.bic_ok && v.bounds_ok && v.groups_ok && !spec_.holdouts.empty()) judge_heldout(v, s, with, heldout_stopped);
  bool pass = v.bic_ok && v.bounds_ok && v.groups_ok && v.heldout_ok;
  if (!heldout_stopped.empty() && !v.heldout_ok) worse = heldout_stopped;
  v.reason = pass ? "passes: delta BIC " + std::to_string(v.delta_bic) +
                        (v.heldout_tested || spec_.holdouts.empty() ? std::string() : "; no hold-out predicts a target it acts on")
                  : std::string(!v.bic_ok ? "delta BIC " + std::to_string(v.delta_bic) + " < 6" :
                                !v.bounds_ok ? "an effect parameter sits at a bound of its prior range" :
                                !v.groups_ok ? "group '" + worse + "' gets worse by more than 1 sigma" :
                                !heldout_stopped.empty() ? heldout_stopped : "held-out gap does not shrink");
  return pass;
}

// No group worse by more than 1 sigma (rms of its whitened residuals); `worse` names the last
// group that is.
bool Diagnosis::groups_ok(const Eigen::VectorXd& z_before, const Eigen::VectorXd& z_after, std::string& worse) const {
  bool ok = true;
  std::map<std::string, std::pair<double, int>> before, after;
  for (size_t i = 0; i < n_; ++i) {
    auto k = static_cast<Eigen::Index>(i);
    auto& b = before[spec_.targets[i].group];
    auto& a = after[spec_.targets[i].group];
    b.first += z_before(k) * z_before(k), ++b.second;
    a.first += z_after(k) * z_after(k), ++a.second;
  }
  for (const auto& [g, b] : before) {
    double rb = std::sqrt(b.first / b.second), ra = std::sqrt(after[g].first / after[g].second);
    if (ra - rb > 1.0) ok = false, worse = g;
  }
  return ok;
}

// The held-out gap of the current model plus the candidate against the current model's, over
// every hold-out; a held-out refit that blew up is not judged (NaN) and leaves its message.
// A hold-out tests an effect only when it predicts a target the effect acts on. One that does not
// (run-in adhesion, a friction term, against the early pin masses) gives a shrinkage that is the
// refit's other coordinates at work, ~0 either way: on the standard LHS-1 heap G = -3e-8 rejected
// run-in adhesion, on the quick LMS-1 one G = +0.005 accepted it, for the same reason. Such hold-outs
// are left out; with none left the effect is judged on the other criteria and says so.
void Diagnosis::judge_heldout(EffectVerdict& v, Selection& s, const std::vector<std::string>& with, std::string& heldout_stopped) {
  double gsum = 0;
  int tested = 0;
  const Effect* e = layer_.effect(v.name);
  for (const auto& h : spec_.holdouts) {
    bool reaches = false;
    for (size_t i : indices(h.predict)) reaches = reaches || effect_acts_on(spec_, *e, i);
    if (!reaches) continue;
    ++tested;
    if (!s.holdout_chi2.count(h.name)) s.holdout_chi2[h.name] = holdout_chi2(s.current, h, nullptr, &s.holdout_stopped[h.name]);
    std::string stopped = s.holdout_stopped[h.name];
    double ce = stopped.empty() ? holdout_chi2(with, h, nullptr, &stopped) : 0.0;
    if (!stopped.empty()) heldout_stopped = stopped;
    double gh = stopped.empty() && std::isfinite(s.holdout_chi2[h.name])
                    ? heldout_shrinkage(ce, s.holdout_chi2[h.name], static_cast<double>(h.predict.size()))
                    : std::numeric_limits<double>::quiet_NaN();
    gsum += gh;
    v.heldout_ok = v.heldout_ok && gh >= 0.0;  // NaN: not judged, not accepted
  }
  v.heldout_tested = tested > 0;
  if (!v.heldout_tested) return;  // heldout_ok stays true, the shrinkage NaN
  v.heldout_shrinkage = gsum / static_cast<double>(tested);
  v.heldout_ok = v.heldout_ok && v.heldout_shrinkage > 0.0;
}

void Diagnosis::accept(EffectVerdict& v, int step, const FitOutcome& fit, Selection& s) {
  v.accepted = true;
  v.step = step;
  s.current.push_back(v.name);
  s.chi2 = fit.chi2;
  s.parameters += static_cast<int>(layer_.effect(v.name)->parameters.size());
  s.z = fit.z;
  cur_theta_ = fit.theta;
  cur_values_ = fit.effects;
  cur_pred_ = fit.prediction;
  s.final_parameters = fit.base_fits;
  for (const auto& fv : fit.effect_fits) s.final_parameters.push_back(fv);
  s.holdout_chi2.clear();
  s.holdout_stopped.clear();
}

}  // namespace regocal::detail
