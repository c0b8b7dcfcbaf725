// The gap map of a prediction: z per target, the global and per-group chi-square tests and the
// residual trends against covariates.
#include <cmath>
#include <set>

#include "optimizer/diagnosis/diagnosis_run.hpp"

namespace regocal::detail {

namespace {

// Residual trends: within each group, z against each covariate (whitened: unit variance, so
// se(slope) = 1 / sqrt(sum (x - xbar)^2)); flagged at |t| > 3.
std::vector<Trend> residual_trends(const DiagnosisSpec& spec, const std::map<std::string, std::vector<size_t>>& groups,
                                   const Eigen::VectorXd& z) {
  std::vector<Trend> trends;
  for (const auto& [name, rows] : groups) {
    std::set<std::string> covs;
    for (size_t i : rows) for (const auto& [c, v] : spec.targets[i].covariates) covs.insert(c);
    for (const auto& c : covs) {
      std::vector<double> x, y;
      for (size_t i : rows) {
        auto it = spec.targets[i].covariates.find(c);
        if (it != spec.targets[i].covariates.end()) x.push_back(it->second), y.push_back(z(static_cast<Eigen::Index>(i)));
      }
      if (x.size() < 3) continue;
      double xm = 0, ym = 0;
      for (size_t k = 0; k < x.size(); ++k) xm += x[k], ym += y[k];
      xm /= static_cast<double>(x.size());
      ym /= static_cast<double>(x.size());
      double sxx = 0, sxy = 0;
      for (size_t k = 0; k < x.size(); ++k) sxx += (x[k] - xm) * (x[k] - xm), sxy += (x[k] - xm) * (y[k] - ym);
      if (!(sxx > 0)) continue;
      Trend t;
      t.covariate = c, t.group = name, t.points = static_cast<int>(x.size());
      t.slope = sxy / sxx;
      t.stderr_ = 1.0 / std::sqrt(sxx);
      t.t = t.slope / t.stderr_;
      t.flagged = std::abs(t.t) > 3.0;
      trends.push_back(t);
    }
  }
  return trends;
}

}  // namespace

GapMap Diagnosis::gap_map(const Prediction& p, int dof_params) const {
  GapMap g;
  Eigen::VectorXd z = whiten(p.mean);
  std::map<std::string, std::vector<size_t>> groups;
  for (size_t i = 0; i < n_; ++i) {
    auto k = static_cast<Eigen::Index>(i);
    const auto& t = spec_.job.targets[i];
    GapEntry e;
    e.name = t.name, e.experiment = t.experiment, e.field = t.field, e.unit = t.unit, e.group = spec_.targets[i].group;
    e.measured = t.value;
    e.simulated = p.mean(k);
    e.sigma_measurement = t.sigma;
    e.seed_sd = seed_sd_(k);
    e.sigma_seed = seed_sd_(k) / std::sqrt(static_cast<double>(seeds_.size()));
    e.sigma_surrogate = sigma_sur_(k);
    e.sigma_total = sig_(k);
    e.z = z(k);
    e.attribution_weak = spec_.targets[i].replicates < 2;
    g.entries.push_back(e);
    g.chi2 += z(k) * z(k);
    groups[e.group].push_back(i);
  }
  g.dof = std::max(1, static_cast<int>(n_) - dof_params);
  g.p_value = chi2_survival(g.chi2, g.dof);
  g.misfit = g.p_value < spec_.alpha;
  g.group_threshold_p = kGroupAlpha / static_cast<double>(groups.size());
  for (const auto& [name, rows] : groups) {
    GroupFlag f;
    f.name = name;
    f.targets = static_cast<int>(rows.size());
    f.attribution_weak = true;
    for (size_t i : rows) {
      double zi = z(static_cast<Eigen::Index>(i));
      f.chi2 += zi * zi;
      f.max_abs_z = std::max(f.max_abs_z, std::abs(zi));
      f.attribution_weak = f.attribution_weak && g.entries[i].attribution_weak;
    }
    f.p_value = chi2_survival(f.chi2, f.targets);
    f.flagged = f.p_value < g.group_threshold_p;
    g.groups.push_back(f);
  }
  g.trends = residual_trends(spec_, groups, z);
  return g;
}

}  // namespace regocal::detail
