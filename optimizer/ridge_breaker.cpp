#include "optimizer/ridge_breaker.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

namespace regocal::detail {

namespace {

std::string fmt(double v, int precision = 4) {
  std::ostringstream s;
  s.precision(precision);
  s << v;
  return s.str();
}

struct Candidate {
  std::string experiment, field;
  double cosine;  // |cos| between the field's gradient at the optimum and the ridge direction
};

// The field's values at every point run so far (X: unit-box points, y: values); false when some
// result lacks it.
bool field_samples(const std::vector<std::pair<Eigen::VectorXd, json>>& rows, const std::string& f, Eigen::Index d,
                   Eigen::MatrixXd& X, Eigen::VectorXd& y) {
  X.resize(static_cast<Eigen::Index>(rows.size()), d);
  y.resize(static_cast<Eigen::Index>(rows.size()));
  for (size_t i = 0; i < rows.size(); ++i) {
    const json* val = find_result_field(rows[i].second, f);
    if (!val || !val->is_number()) return false;
    X.row(static_cast<Eigen::Index>(i)) = rows[i].first.transpose();
    y(static_cast<Eigen::Index>(i)) = val->get<double>();
  }
  return true;
}

// Fits a GP to every other numeric field of the experiments already run and compares its gradient
// at the optimum with the ridge direction (unit vector v); sorted by |cos|, largest first.
std::vector<Candidate> breaker_candidates(const JobSpec& spec, const Runner& runner, const Eigen::VectorXd& u_opt,
                                          const Eigen::VectorXd& v) {
  std::vector<Candidate> candidates;
  const Eigen::Index d = u_opt.size();
  for (const auto& [experiment, rows] : runner.results) {
    if (rows.size() < 3) continue;
    std::set<std::string> fields;
    for (const auto& f : numeric_result_fields(rows.back().second)) fields.insert(f);
    for (const auto& f : fields) {
      if (bookkeeping_field(f)) continue;
      bool is_target = std::any_of(spec.targets.begin(), spec.targets.end(),
                                   [&](const TargetSpec& t) { return t.experiment == experiment && t.field == f; });
      if (is_target) continue;
      Eigen::MatrixXd X;
      Eigen::VectorXd y;
      if (!field_samples(rows, f, d, X, y)) continue;
      double sd = std::sqrt((y.array() - y.mean()).square().sum() / std::max<Eigen::Index>(1, y.size() - 1));
      if (!(sd > 1e-12 * std::max(1.0, std::abs(y.mean())))) continue;  // the field does not vary
      GaussianProcess gp(Eigen::VectorXd::Zero(d), Eigen::VectorXd::Ones(d));
      GpFitOptions o;
      o.restarts = 1;
      gp.fit(X, y, Eigen::VectorXd(), o);
      Eigen::VectorXd g = gp.mean_gradient(u_opt);
      // A gradient below 5% of the field's spread per box width is indistinguishable from noise.
      if (g.norm() < 0.05 * sd) continue;
      candidates.push_back({experiment, f, std::abs(g.dot(v)) / g.norm()});
    }
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) { return a.cosine > b.cosine; });
  return candidates;
}

// Experiments of the job without targets whose configs the ridge parameters set.
std::vector<std::string> untargeted_experiments(const JobSpec& spec, const std::vector<std::string>& ridge_params) {
  std::vector<std::string> others;
  for (const auto& [id, cfg] : spec.experiments) {
    if (std::any_of(spec.targets.begin(), spec.targets.end(), [&](const TargetSpec& t) { return t.experiment == id; })) continue;
    for (const auto& p : spec.parameters) {
      if (std::find(ridge_params.begin(), ridge_params.end(), p.name) == ridge_params.end()) continue;
      if (std::any_of(p.keys.begin(), p.keys.end(), [&](const ParameterKey& k) { return k.experiment == id; })) {
        others.push_back(id);
        break;
      }
    }
  }
  return others;
}

}  // namespace

bool bookkeeping_field(const std::string& f) {
  static const std::set<std::string> names = {"particles", "steps", "simulated_s", "wall_s", "threads", "seed"};
  // Read-out internals (how many points a regression used, the band it used, bin widths) and
  // particle counts change with a parameter but are not measurable quantities of the lab test.
  static const std::set<std::string> leaves = {"points", "particle_count", "bin_width_m", "radius_min_m", "radius_max_m",
                                               "time_step_s", "rayleigh_time_step_s", "intercept_m"};
  const std::string leaf = f.substr(f.rfind('.') == std::string::npos ? 0 : f.rfind('.') + 1);
  return names.count(f) > 0 || f.find("seed") != std::string::npos || leaves.count(leaf) > 0 || leaf.rfind("particles", 0) == 0 ||
         f.rfind("stages", 0) == 0;
}

std::string ridge_breaker(const JobSpec& spec, const Runner& runner, const Eigen::VectorXd& u_opt,
                          const Eigen::VectorXd& direction_searched, const std::vector<std::string>& ridge_params,
                          double target_cosine) {
  std::vector<Candidate> candidates;
  double vnorm = direction_searched.norm();
  if (u_opt.size() > 0 && vnorm > 1e-12) candidates = breaker_candidates(spec, runner, u_opt, direction_searched / vnorm);
  std::string names;
  for (const auto& p : ridge_params) names += (names.empty() ? "" : " and ") + p;
  std::ostringstream s;
  if (ridge_params.size() == 1) {
    s << "The targets do not constrain " << names << " at the optimum (no target changes along it, |cos| <= " << fmt(target_cosine, 2) << "). ";
  } else {
    s << "The targets constrain " << names << " only in combination (their gradients are nearly perpendicular to the ridge direction, |cos| <= "
      << fmt(target_cosine, 2) << "). ";
  }
  // A field breaks the ridge when it varies along it clearly more than the targets do. (Both tests
  // are written out: a NaN cosine passes neither.)
  const double breaking_cosine = std::max(0.2, 3.0 * target_cosine);
  const bool field_breaks = !candidates.empty() && candidates.front().cosine > breaking_cosine;
  const bool no_field_breaks = candidates.empty() || candidates.front().cosine <= breaking_cosine;
  if (field_breaks) {
    const auto& c = candidates.front();
    s << "A measured target on '" << c.field << "' of experiment '" << c.experiment << "' would break it: its sensitivity points "
      << fmt(c.cosine, 2) << " (cosine) along the ridge.";
  } else {
    s << "No result field computed so far varies along the ridge.";
  }
  const std::vector<std::string> others = untargeted_experiments(spec, ridge_params);
  for (const auto& id : others) s << " Experiment '" << id << "' of this job depends on these parameters but has no target yet; a target from it adds an independent constraint.";
  if (no_field_breaks && others.empty()) {
    s << " A second reading under other conditions (the same experiment with a different `fixed` setting, e.g. another fill or speed) "
         "or a different experiment that depends on "
      << names << " separately (for friction: a pin-on-disc friction target) is needed.";
  }
  return s.str();
}

}  // namespace regocal::detail
