#include "optimizer/calibration.hpp"

#include <chrono>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include "optimizer/baselines.hpp"
#include "optimizer/bayes_loop.hpp"
#include "optimizer/design.hpp"
#include "optimizer/least_squares.hpp"
#include "optimizer/linear_parameter.hpp"
#include "optimizer/nlopt_search.hpp"

namespace regocal {

double to_unit(const ParameterSpec& p, double v) {
  if (p.log_scale) return (std::log(v) - std::log(p.lower)) / (std::log(p.upper) - std::log(p.lower));
  return (v - p.lower) / (p.upper - p.lower);
}

double from_unit(const ParameterSpec& p, double u) {
  if (p.log_scale) return std::exp(std::log(p.lower) + u * (std::log(p.upper) - std::log(p.lower)));
  return p.lower + u * (p.upper - p.lower);
}

namespace {

// d(value)/du of the unit-box map.
double unit_derivative(const ParameterSpec& p, double u) {
  if (p.log_scale) return from_unit(p, u) * (std::log(p.upper) - std::log(p.lower));
  return p.upper - p.lower;
}

// Result fields that describe the run, not the physics: never proposed as targets.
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

std::string fmt(double v, int precision = 4) {
  std::ostringstream s;
  s.precision(precision);
  s << v;
  return s.str();
}

// Everything the calibration needs to run configs and read results.
class Runner {
 public:
  Runner(const JobSpec& spec, Evaluator& ev, const CalibrationOptions& options)
      : spec_(spec), ev_(ev), options_(options), experiments_(target_experiments(spec)), start_(std::chrono::steady_clock::now()) {
    for (size_t i = 0; i < spec.parameters.size(); ++i) {
      if (!spec.parameters[i].linear) searched.push_back(static_cast<int>(i));
    }
    context_.threads = options.threads;
    context_.cancel = options.cancel;
  }

  std::vector<int> searched;
  std::function<double(const Eigen::VectorXd&)> misfit_fn;  // for the progress report
  int requested = 0, cached = 0, simulated = 0;
  double best_misfit = std::numeric_limits<double>::infinity();
  std::map<std::string, std::vector<std::pair<Eigen::VectorXd, json>>> results;  // experiment -> (u, result)

  std::vector<double> values_at(const Eigen::VectorXd& u) const {
    std::vector<double> v(spec_.parameters.size());
    for (size_t i = 0; i < spec_.parameters.size(); ++i) v[i] = spec_.parameters[i].reference;
    for (size_t k = 0; k < searched.size(); ++k) v[static_cast<size_t>(searched[k])] = from_unit(spec_.parameters[static_cast<size_t>(searched[k])], u(static_cast<Eigen::Index>(k)));
    return v;
  }

  // Runs every target experiment at each point (optionally with a seed offset); returns per point
  // the target outputs (linear parameters at their reference).
  std::vector<Eigen::VectorXd> run(const std::vector<Eigen::VectorXd>& points, const std::vector<int>& seed_offsets,
                                   const std::string& stage, std::map<std::string, json>* raw = nullptr) {
    std::vector<json> configs;
    for (size_t p = 0; p < points.size(); ++p) {
      auto values = values_at(points[p]);
      for (const auto& id : experiments_) {
        json c = experiment_config(spec_, id, values);
        if (seed_offsets[p] != 0) {
          const json* s = find_result_field(c, spec_.noise_seed_key);
          long base = s && s->is_number_integer() ? s->get<long>() : 0;
          apply_override(c, spec_.noise_seed_key, json(base + 1000003L * seed_offsets[p]));
        }
        configs.push_back(std::move(c));
      }
    }
    // A config already run (the check point can coincide with a loop point) is not requested again.
    std::vector<json> fresh;
    std::vector<std::string> dumps;
    for (const auto& c : configs) {
      dumps.push_back(c.dump());
      if (!memo_.count(dumps.back()) && std::find(fresh.begin(), fresh.end(), c) == fresh.end()) fresh.push_back(c);
    }
    std::vector<Evaluation> fresh_evals = fresh.empty() ? std::vector<Evaluation>{} : ev_.evaluate_batch(fresh, context_);
    if (fresh_evals.size() != fresh.size()) throw std::runtime_error("evaluator returned " + std::to_string(fresh_evals.size()) + " results for " + std::to_string(fresh.size()) + " configs");
    for (size_t i = 0; i < fresh.size(); ++i) {
      ++requested;
      if (fresh_evals[i].cached) ++cached;
      else ++simulated;
      memo_[fresh[i].dump()] = fresh_evals[i];
    }
    std::vector<Evaluation> evals;
    for (const auto& dmp : dumps) evals.push_back(memo_.at(dmp));
    std::vector<Eigen::VectorXd> out;
    for (size_t p = 0; p < points.size(); ++p) {
      std::map<std::string, const json*> by_experiment;
      for (size_t e = 0; e < experiments_.size(); ++e) {
        const Evaluation& ev = evals[p * experiments_.size() + e];
        by_experiment[experiments_[e]] = &ev.result;
        if (seed_offsets[p] == 0) results[experiments_[e]].push_back({points[p], ev.result});
        if (raw) (*raw)[experiments_[e]] = json{{"result", ev.result}, {"cached", ev.cached}, {"key", ev.key}};
      }
      Eigen::VectorXd y(static_cast<Eigen::Index>(spec_.targets.size()));
      for (size_t j = 0; j < spec_.targets.size(); ++j) {
        const auto& t = spec_.targets[j];
        const json* v = find_result_field(*by_experiment[t.experiment], t.field);
        if (!v || !v->is_number()) {
          std::string fields;
          for (const auto& f : numeric_result_fields(*by_experiment[t.experiment])) fields += (fields.empty() ? "" : ", ") + f;
          throw ConfigError("targets[" + std::to_string(j) + "].field",
                            "result of experiment '" + t.experiment + "' has no numeric field '" + t.field + "'; numeric fields are: " + fields);
        }
        y(static_cast<Eigen::Index>(j)) = v->get<double>();
      }
      if (misfit_fn && seed_offsets[p] == 0) best_misfit = std::min(best_misfit, misfit_fn(y));
      out.push_back(y);
    }
    report(stage);
    return out;
  }

  void report(const std::string& stage) {
    if (!options_.progress) return;
    CalibrationProgress pr;
    pr.evaluations = requested;
    pr.budget = spec_.budget;
    pr.cached = cached;
    pr.best_misfit = best_misfit;
    double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    pr.seconds_left = requested > 0 ? elapsed / requested * std::max(0, spec_.budget - requested) : -1.0;
    pr.stage = stage;
    options_.progress(pr);
  }

  size_t experiments() const { return experiments_.size(); }

 private:
  const JobSpec& spec_;
  Evaluator& ev_;
  const CalibrationOptions& options_;
  std::vector<std::string> experiments_;
  RunContext context_;
  std::map<std::string, Evaluation> memo_;  // config dump -> evaluation
  std::chrono::steady_clock::time_point start_;
};

// chi^2 with every linear parameter profiled out (closed-form, clipped to its bounds).
struct Misfit {
  std::vector<double> targets, sigmas;
  std::vector<int> linear_of;  // per target: index into `linear` or -1
  struct Linear {
    double lo, hi;  // bounds of k / k0
  };
  std::vector<Linear> linear;

  std::vector<double> scales(const Eigen::VectorXd& y) const {
    std::vector<double> alpha(linear.size(), 1.0);
    for (size_t l = 0; l < linear.size(); ++l) {
      double sff = 0.0, sft = 0.0;
      for (size_t j = 0; j < targets.size(); ++j) {
        if (linear_of[j] != static_cast<int>(l)) continue;
        double w = 1.0 / (sigmas[j] * sigmas[j]), f = y(static_cast<Eigen::Index>(j));
        sff += w * f * f;
        sft += w * f * targets[j];
      }
      if (sff > 0.0) alpha[l] = std::min(linear[l].hi, std::max(linear[l].lo, sft / sff));
    }
    return alpha;
  }
  double operator()(const Eigen::VectorXd& y) const {
    auto alpha = scales(y);
    double chi2 = 0.0;
    for (size_t j = 0; j < targets.size(); ++j) {
      double a = linear_of[j] >= 0 ? alpha[static_cast<size_t>(linear_of[j])] : 1.0;
      double r = (a * y(static_cast<Eigen::Index>(j)) - targets[j]) / sigmas[j];
      chi2 += r * r;
    }
    return chi2;
  }
};

// Which result field, not yet a target, would constrain the ridge direction: fit a GP to every
// other numeric field of the experiments already run, and compare its gradient at the optimum with
// the ridge direction (in unit-box coordinates of the searched parameters).
std::string ridge_breaker(const JobSpec& spec, const Runner& runner, const Eigen::VectorXd& u_opt,
                          const Eigen::VectorXd& direction_searched, const std::vector<std::string>& ridge_params,
                          double target_cosine) {
  struct Candidate {
    std::string experiment, field;
    double cosine;
  };
  std::vector<Candidate> candidates;
  const Eigen::Index d = u_opt.size();
  double vnorm = direction_searched.norm();
  if (d > 0 && vnorm > 1e-12) {
    Eigen::VectorXd v = direction_searched / vnorm;
    for (const auto& [experiment, rows] : runner.results) {
      if (rows.size() < 3) continue;
      std::set<std::string> fields;
      for (const auto& f : numeric_result_fields(rows.back().second)) fields.insert(f);
      for (const auto& f : fields) {
        if (bookkeeping_field(f)) continue;
        bool is_target = std::any_of(spec.targets.begin(), spec.targets.end(),
                                     [&](const TargetSpec& t) { return t.experiment == experiment && t.field == f; });
        if (is_target) continue;
        Eigen::MatrixXd X(static_cast<Eigen::Index>(rows.size()), d);
        Eigen::VectorXd y(static_cast<Eigen::Index>(rows.size()));
        bool ok = true;
        for (size_t i = 0; i < rows.size(); ++i) {
          const json* val = find_result_field(rows[i].second, f);
          if (!val || !val->is_number()) {
            ok = false;
            break;
          }
          X.row(static_cast<Eigen::Index>(i)) = rows[i].first.transpose();
          y(static_cast<Eigen::Index>(i)) = val->get<double>();
        }
        if (!ok) continue;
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
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) { return a.cosine > b.cosine; });
  std::string names;
  for (const auto& p : ridge_params) names += (names.empty() ? "" : " and ") + p;
  std::ostringstream s;
  if (ridge_params.size() == 1) {
    s << "The targets do not constrain " << names << " at the optimum (no target changes along it, |cos| <= " << fmt(target_cosine, 2) << "). ";
  } else {
    s << "The targets constrain " << names << " only in combination (their gradients are nearly perpendicular to the ridge direction, |cos| <= "
      << fmt(target_cosine, 2) << "). ";
  }
  if (!candidates.empty() && candidates.front().cosine > std::max(0.2, 3.0 * target_cosine)) {
    const auto& c = candidates.front();
    s << "A measured target on '" << c.field << "' of experiment '" << c.experiment << "' would break it: its sensitivity points "
      << fmt(c.cosine, 2) << " (cosine) along the ridge.";
  } else {
    s << "No result field computed so far varies along the ridge.";
  }
  // Experiments of the job without targets whose configs the ridge parameters set.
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
  for (const auto& id : others) s << " Experiment '" << id << "' of this job depends on these parameters but has no target yet; a target from it adds an independent constraint.";
  if (candidates.empty() || candidates.front().cosine <= std::max(0.2, 3.0 * target_cosine)) {
    if (others.empty()) {
      s << " A second reading under other conditions (the same experiment with a different `fixed` setting, e.g. another fill or speed) "
           "or a different experiment that depends on "
        << names << " separately (for friction: a pin-on-disc friction target) is needed.";
    }
  }
  return s.str();
}

}  // namespace

namespace {
Misfit build_misfit(const JobSpec& spec);
}  // namespace

CalibrationResult calibrate(const JobSpec& spec, Evaluator& evaluator, const CalibrationOptions& options) {
  Runner runner(spec, evaluator, options);
  CalibrationResult out;
  out.name = spec.name;
  out.simulant = spec.simulant;
  out.searched = runner.searched;
  out.fidelity = json::object();
  for (const auto& [id, f] : spec.fidelity) out.fidelity[id] = f;
  const int m = static_cast<int>(spec.targets.size());
  const int d = static_cast<int>(runner.searched.size());
  const int E = static_cast<int>(runner.experiments());

  // The misfit with linear parameters profiled.
  Misfit misfit = build_misfit(spec);
  runner.misfit_fn = [&misfit](const Eigen::VectorXd& y) { return misfit(y); };
  std::vector<int> linear_params;
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    if (spec.parameters[i].linear) linear_params.push_back(static_cast<int>(i));
  }
  Eigen::VectorXd sigma(m), given_noise(m);
  for (int j = 0; j < m; ++j) {
    sigma(j) = spec.targets[static_cast<size_t>(j)].sigma;
    given_noise(j) = spec.targets[static_cast<size_t>(j)].noise_sd * spec.targets[static_cast<size_t>(j)].noise_sd;
  }
  // Targets per linear parameter: profiling k out of its n_l targets removes one degree of freedom.
  std::vector<int> linear_group_size(linear_params.size(), 0);
  for (int j = 0; j < m; ++j) {
    if (misfit.linear_of[static_cast<size_t>(j)] >= 0) ++linear_group_size[static_cast<size_t>(misfit.linear_of[static_cast<size_t>(j)])];
  }
  auto threshold_for = [&](const Eigen::VectorXd& noise) {
    // E[chi^2] at the true parameters: each residual has variance sigma^2 + noise^2, in units of
    // sigma^2 that is 1 + noise/sigma^2. A target whose linear parameter is solved from n_l targets
    // keeps (n_l - 1)/n_l of that (one degree of freedom per profiled parameter; exact for equal
    // weights): a target that alone determines its k has residual 0, whatever its noise.
    double e = 0.0;
    for (int j = 0; j < m; ++j) {
      const int l = misfit.linear_of[static_cast<size_t>(j)];
      const double kept = l >= 0 ? (linear_group_size[static_cast<size_t>(l)] - 1.0) / linear_group_size[static_cast<size_t>(l)] : 1.0;
      e += kept * (1.0 + noise(j) / (sigma(j) * sigma(j)));
    }
    return e;
  };

  // Budget in DEM evaluations: every point runs E experiments; keep E for the check at the optimum.
  int reserve = options.check_evaluation ? E : 0;
  int point_budget = (spec.budget - reserve) / std::max(1, E);
  Eigen::VectorXd u_opt(d);
  Eigen::VectorXd noise_variance = given_noise;
  std::vector<GaussianProcess> gps;
  std::vector<double> alpha(linear_params.size(), 1.0);
  Eigen::MatrixXd covariance_unit;  // over [searched u..., linear alpha...]
  Eigen::MatrixXd jacobian_scaled;
  std::string covariance_note;

  if (d == 0) {
    out.stop_reason = "linear_only";
  } else {
    if (point_budget < 2) {
      throw ConfigError("budget", "is too small: " + std::to_string(spec.budget) + " evaluations leave fewer than 2 points of " +
                                      std::to_string(E) + " experiment runs each (plus the check evaluation)");
    }
    LoopProblem problem;
    problem.dimension = d;
    problem.outputs = m;
    problem.misfit = [&misfit](const Eigen::VectorXd& y) { return misfit(y); };
    problem.output_sigma = sigma;
    problem.misfit_threshold_for = threshold_for;
    // "Converged" needs a floor that resolves every target: one DEM run scattering by more than
    // 2 sigma matches the target by luck (e.g. a heap that barely forms: 14 deg between seeds
    // against a sigma of 1.4 deg). A target that alone fixes its linear parameter is matched
    // exactly whatever its noise, so it has no limit.
    problem.noise_limit.resize(m);
    for (int j = 0; j < m; ++j) {
      const int l = misfit.linear_of[static_cast<size_t>(j)];
      const bool alone = l >= 0 && linear_group_size[static_cast<size_t>(l)] == 1;
      problem.noise_limit(j) = alone ? std::numeric_limits<double>::infinity() : 4.0 * sigma(j) * sigma(j);
    }
    std::string stage = "design";
    problem.evaluate = [&](const std::vector<Eigen::VectorXd>& pts) {
      auto ys = runner.run(pts, std::vector<int>(pts.size(), 0), stage);
      stage = "search";
      return ys;
    };
    problem.replicate = [&](const Eigen::VectorXd& u, int r) {
      std::vector<int> offsets;
      for (int i = 1; i <= r; ++i) offsets.push_back(i);
      return runner.run(std::vector<Eigen::VectorXd>(static_cast<size_t>(r), u), offsets, "noise");
    };
    LoopOptions lo;
    lo.budget = point_budget;
    lo.batch_size = spec.batch_size;
    lo.seed = spec.seed;
    lo.gp.seed = spec.seed + 1;
    // Length scales of at least a tenth of the box: a DEM result does not vary on a finer scale over
    // a calibration box, and with the loop's ~10-20 points (noise replicates stacked on a few sites)
    // the likelihood otherwise collapses a noisy target's scale to the floor (measured on the engine
    // twin: cohesive h/r at 0.02 in ln gamma), its mean is flat between the sites and the Ceres
    // standard error of that parameter came out 40-170 x its value.
    lo.gp.min_length_scale = 0.1;
    lo.noise_replicates = spec.noise_seeds;
    lo.noise_variance = given_noise;
    lo.progress = [&](const LoopState&) { return !(options.cancel && options.cancel->load()); };
    LoopResult loop = run_bayes_loop(problem, lo);
    out.stop_reason = loop.stop_reason;
    noise_variance = loop.noise_variance;
    gps = loop.surrogates;
    u_opt = loop.points.row(loop.incumbent).transpose();
    out.misfit_history.assign(loop.misfits.data(), loop.misfits.data() + loop.misfits.size());
    out.points.resize(loop.points.rows(), d);
    for (Eigen::Index i = 0; i < loop.points.rows(); ++i) {
      for (int k = 0; k < d; ++k) out.points(i, k) = from_unit(spec.parameters[static_cast<size_t>(runner.searched[static_cast<size_t>(k)])], loop.points(i, k));
    }
    out.outputs = loop.outputs;

    // Ceres on the surrogate means over [u (searched), alpha = k / k0 (linear)].
    const int nl = static_cast<int>(linear_params.size());
    Eigen::VectorXd mean0(m);
    for (int j = 0; j < m; ++j) mean0(j) = gps[static_cast<size_t>(j)].predict(u_opt).mean;
    auto alpha0 = misfit.scales(mean0);
    // The noise floor is measured on outputs at the linear parameters' reference k0; in the residual
    // (alpha g - t) it is scaled by alpha = k / k0 like the output itself.
    Eigen::VectorXd sigma_eff(m);
    for (int j = 0; j < m; ++j) {
      const int l = misfit.linear_of[static_cast<size_t>(j)];
      const double a = l >= 0 ? alpha0[static_cast<size_t>(l)] : 1.0;
      sigma_eff(j) = std::sqrt(sigma(j) * sigma(j) + a * a * noise_variance(j));
    }
    ResidualModel model;
    model.parameters = d + nl;
    model.residuals = m;
    model.evaluate = [&](const double* x, double* r, double* J) {
      Eigen::VectorXd u = Eigen::Map<const Eigen::VectorXd>(x, d);
      for (int j = 0; j < m; ++j) {
        int l = misfit.linear_of[static_cast<size_t>(j)];
        double a = l >= 0 ? x[d + l] : 1.0;
        double g = gps[static_cast<size_t>(j)].predict(u).mean;
        r[j] = (a * g - misfit.targets[static_cast<size_t>(j)]) / sigma_eff(j);
        if (J) {
          Eigen::VectorXd grad = gps[static_cast<size_t>(j)].mean_gradient(u);
          for (int k = 0; k < d; ++k) J[j * (d + nl) + k] = a * grad(k) / sigma_eff(j);
          for (int k = 0; k < nl; ++k) J[j * (d + nl) + d + k] = (k == l) ? g / sigma_eff(j) : 0.0;
        }
      }
    };
    Eigen::VectorXd start(d + nl), lower(d + nl), upper(d + nl);
    start.head(d) = u_opt;
    lower.head(d).setZero();
    upper.head(d).setOnes();
    for (int k = 0; k < nl; ++k) {
      start(d + k) = alpha0[static_cast<size_t>(k)];
      lower(d + k) = misfit.linear[static_cast<size_t>(k)].lo;
      upper(d + k) = misfit.linear[static_cast<size_t>(k)].hi;
    }
    LeastSquaresFit fit = fit_least_squares(model, start, lower, upper);
    u_opt = fit.solution.head(d);
    for (int k = 0; k < nl; ++k) alpha[static_cast<size_t>(k)] = fit.solution(d + k);
    covariance_unit = fit.covariance;
    covariance_note = fit.covariance_note;
    jacobian_scaled = fit.jacobian;
    for (int k = 0; k < nl; ++k) jacobian_scaled.col(d + k) *= (upper(d + k) - lower(d + k));  // alpha on its range
  }

  // Check evaluation at the optimum (through the Evaluator, like every DEM run).
  Eigen::VectorXd y_check(m);
  bool have_check = false;
  if (options.check_evaluation || d == 0) {
    std::map<std::string, json> raw;
    y_check = runner.run({u_opt}, {0}, "check", &raw)[0];
    have_check = true;
    out.check_evaluation = json::object();
    for (const auto& [id, r] : raw) out.check_evaluation[id] = r;
  }

  // Linear parameters: closed form from the simulated fields at the optimum.
  std::vector<LinearSolution> linear_solutions;
  for (size_t k = 0; k < linear_params.size(); ++k) {
    const auto& p = spec.parameters[static_cast<size_t>(linear_params[k])];
    std::vector<double> f, t, s;
    for (int j = 0; j < m; ++j) {
      if (misfit.linear_of[static_cast<size_t>(j)] != static_cast<int>(k)) continue;
      f.push_back(have_check ? y_check(j) : gps[static_cast<size_t>(j)].predict(u_opt).mean);
      t.push_back(misfit.targets[static_cast<size_t>(j)]);
      // Noise measured at k0 (the fields f are at k0), scaled by k / k0 of the surrogate fit (1
      // without searched parameters).
      s.push_back(std::sqrt(sigma(j) * sigma(j) + alpha[k] * alpha[k] * noise_variance(j)));
    }
    linear_solutions.push_back(solve_linear_parameter(Eigen::Map<Eigen::VectorXd>(f.data(), static_cast<Eigen::Index>(f.size())),
                                                      Eigen::Map<Eigen::VectorXd>(t.data(), static_cast<Eigen::Index>(t.size())),
                                                      Eigen::Map<Eigen::VectorXd>(s.data(), static_cast<Eigen::Index>(s.size())),
                                                      p.reference, p.lower, p.upper));
  }

  // Parameter estimates (physical units) and correlations.
  const int nl = static_cast<int>(linear_params.size());
  Eigen::VectorXd scale(d + nl);
  for (int k = 0; k < d; ++k) scale(k) = unit_derivative(spec.parameters[static_cast<size_t>(runner.searched[static_cast<size_t>(k)])], u_opt(k));
  for (int k = 0; k < nl; ++k) scale(d + k) = spec.parameters[static_cast<size_t>(linear_params[static_cast<size_t>(k)])].reference;
  std::vector<std::string> order;
  for (int k = 0; k < d; ++k) order.push_back(spec.parameters[static_cast<size_t>(runner.searched[static_cast<size_t>(k)])].name);
  for (int k = 0; k < nl; ++k) order.push_back(spec.parameters[static_cast<size_t>(linear_params[static_cast<size_t>(k)])].name);
  Eigen::MatrixXd cov_phys;
  if (d > 0) cov_phys = scale.asDiagonal() * covariance_unit * scale.asDiagonal();
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    const auto& p = spec.parameters[i];
    ParameterEstimate e;
    e.name = p.name;
    e.unit = p.unit;
    e.lower = p.lower;
    e.upper = p.upper;
    e.linear = p.linear;
    if (p.linear) {
      size_t k = static_cast<size_t>(std::find(linear_params.begin(), linear_params.end(), static_cast<int>(i)) - linear_params.begin());
      e.value = linear_solutions[k].value;
      e.stderr_ = linear_solutions[k].stderr_;
      e.clipped = linear_solutions[k].clipped;
    } else {
      int k = static_cast<int>(std::find(runner.searched.begin(), runner.searched.end(), static_cast<int>(i)) - runner.searched.begin());
      e.value = from_unit(p, u_opt(k));
      e.stderr_ = std::sqrt(std::max(0.0, cov_phys(k, k)));
      e.at_bound = u_opt(k) <= 1e-9 || u_opt(k) >= 1.0 - 1e-9;
    }
    out.parameters.push_back(e);
  }
  out.correlation_names = order;
  out.covariance_note = d > 0 ? covariance_note : "only linear parameters: standard errors from the weighted least-squares fit";
  if (d > 0) {
    out.correlations = correlation_matrix(covariance_unit);
    RidgeAnalysis ra = analyse_ridge(jacobian_scaled, out.correlations);
    out.ridge.present = ra.present;
    out.ridge.condition_number = ra.condition_number;
    out.ridge.max_abs_correlation = ra.max_abs_correlation;
    out.ridge.direction.assign(ra.direction.data(), ra.direction.data() + ra.direction.size());
    if (ra.present) {
      for (int idx : ra.parameters) out.ridge.parameters.push_back(order[static_cast<size_t>(idx)]);
      // How perpendicular the current targets' gradients are to the ridge (largest |cos|).
      double target_cos = 0.0;
      for (Eigen::Index j = 0; j < jacobian_scaled.rows(); ++j) {
        double n = jacobian_scaled.row(j).norm();
        if (n > 0) target_cos = std::max(target_cos, std::abs(jacobian_scaled.row(j).dot(ra.direction)) / n);
      }
      out.ridge.breaker = ridge_breaker(spec, runner, u_opt, ra.direction.head(d), out.ridge.parameters, target_cos);
    }
  } else {
    out.correlations = Eigen::MatrixXd::Identity(nl, nl);
  }

  // Residuals: surrogate and DEM side by side, linear parameters applied.
  std::vector<double> alpha_final(linear_params.size());
  for (size_t k = 0; k < linear_params.size(); ++k) alpha_final[k] = linear_solutions[k].value / spec.parameters[static_cast<size_t>(linear_params[k])].reference;
  out.misfit = 0.0;
  out.surrogate_misfit = 0.0;
  for (int j = 0; j < m; ++j) {
    const auto& t = spec.targets[static_cast<size_t>(j)];
    int l = misfit.linear_of[static_cast<size_t>(j)];
    double a = l >= 0 ? alpha_final[static_cast<size_t>(l)] : 1.0;
    TargetResidual r;
    r.name = t.name;
    r.experiment = t.experiment;
    r.field = t.field;
    r.unit = t.unit;
    r.measured = t.value;
    r.sigma = t.sigma;
    r.noise_sd = std::sqrt(noise_variance(j));
    if (d > 0) {
      auto p = gps[static_cast<size_t>(j)].predict(u_opt);
      r.surrogate = a * p.mean;
      r.surrogate_sd = std::abs(a) * std::sqrt(p.variance);
    } else {
      r.surrogate = a * y_check(j);
    }
    r.simulated = have_check ? a * y_check(j) : r.surrogate;
    r.residual = (r.simulated - t.value) / t.sigma;
    out.misfit += r.residual * r.residual;
    out.surrogate_misfit += std::pow((r.surrogate - t.value) / t.sigma, 2);
    out.residuals.push_back(r);
    out.linear_scale.push_back(a);
  }
  out.misfit_threshold = threshold_for(noise_variance);
  if (have_check) out.misfit_history.push_back(out.misfit);
  out.surrogates = std::move(gps);
  out.evaluations_simulated = runner.simulated;
  out.evaluations_cached = runner.cached;
  runner.best_misfit = std::min(runner.best_misfit, out.misfit);
  runner.report("done");
  return out;
}

namespace {

Misfit build_misfit(const JobSpec& spec) {
  Misfit misfit;
  std::vector<std::string> linear_names;
  for (const auto& p : spec.parameters) {
    if (!p.linear) continue;
    linear_names.push_back(p.name);
    misfit.linear.push_back({p.lower / p.reference, p.upper / p.reference});
  }
  for (const auto& t : spec.targets) {
    misfit.targets.push_back(t.value);
    misfit.sigmas.push_back(t.sigma);
    auto it = std::find(linear_names.begin(), linear_names.end(), t.depends_linearly_on);
    misfit.linear_of.push_back(t.depends_linearly_on.empty() || it == linear_names.end() ? -1 : static_cast<int>(it - linear_names.begin()));
  }
  return misfit;
}

struct BaselineRun {
  Runner runner;
  Misfit misfit;
  BaselineResult result;
  double threshold;
  BaselineRun(const JobSpec& spec, Evaluator& ev, const CalibrationOptions& o, double thr)
      : runner(spec, ev, o), misfit(build_misfit(spec)), threshold(thr) {}
  double at(const Eigen::VectorXd& u) {
    double f = misfit(runner.run({u}, {0}, "baseline")[0]);
    result.misfit_history.push_back(f);
    result.evaluations = runner.requested;
    if (result.misfit_history.size() == 1 || f < result.best_misfit) {
      result.best_misfit = f;
      result.best_values.clear();
      for (size_t k = 0; k < runner.searched.size(); ++k) result.best_values.push_back(u(static_cast<Eigen::Index>(k)));
    }
    if (result.evaluations_to_threshold < 0 && f <= threshold) result.evaluations_to_threshold = runner.requested;
    return f;
  }
  void finish(const JobSpec& spec) {
    for (size_t k = 0; k < result.best_values.size(); ++k) {
      result.best_values[k] = from_unit(spec.parameters[static_cast<size_t>(runner.searched[k])], result.best_values[k]);
    }
  }
};

}  // namespace

BaselineResult run_direct_bobyqa(const JobSpec& spec, Evaluator& evaluator, int max_evaluations, double threshold, int threads) {
  CalibrationOptions o;
  o.threads = threads;
  BaselineRun run(spec, evaluator, o, threshold);
  run.result.method = "bobyqa";
  const int d = static_cast<int>(run.runner.searched.size());
  if (d == 0) throw ConfigError("parameters", "the BOBYQA baseline needs at least one searched parameter");
  const int per_point = static_cast<int>(target_experiments(spec).size());
  NloptSearch search;
  search.algorithm = nlopt::LN_BOBYQA;
  search.lower.assign(static_cast<size_t>(d), 0.0);
  search.upper.assign(static_cast<size_t>(d), 1.0);
  search.initial_step = 0.25;
  search.max_evaluations = std::max(1, max_evaluations / std::max(1, per_point));
  search.xtol_abs = 1e-6;
  if (std::isfinite(threshold)) search.stop_value = threshold;
  // A DEM run that fails inside the objective stops the baseline with its error.
  search.early_stop = NloptEarlyStop::roundoff_or_forced;
  const NloptObjective objective = [&run](const std::vector<double>& x, std::vector<double>&) {
    return run.at(Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(x.size())));
  };
  std::vector<double> x(static_cast<size_t>(d), 0.5);
  run_nlopt(search, objective, x);
  run.finish(spec);
  return run.result;
}

BaselineResult run_lhs_best_of_n(const JobSpec& spec, Evaluator& evaluator, int n, double threshold, int threads) {
  CalibrationOptions o;
  o.threads = threads;
  BaselineRun run(spec, evaluator, o, threshold);
  run.result.method = "lhs";
  const int d = static_cast<int>(run.runner.searched.size());
  if (d == 0) throw ConfigError("parameters", "the Latin-hypercube baseline needs at least one searched parameter");
  Eigen::MatrixXd design = latin_hypercube(std::max(1, n), d, spec.seed);
  for (Eigen::Index i = 0; i < design.rows(); ++i) run.at(design.row(i).transpose());
  run.finish(spec);
  return run.result;
}

json to_json(const CalibrationResult& r) {
  json j;
  j["name"] = r.name;
  j["simulant"] = r.simulant;
  j["parameters"] = json::object();
  for (const auto& p : r.parameters) {
    json e = {{"value", p.value}, {"stderr", p.stderr_}, {"unit", p.unit}, {"bounds", {p.lower, p.upper}},
              {"solve", p.linear ? "linear" : "search"}};
    if (p.linear) e["clipped_to_bounds"] = p.clipped;
    else e["at_bound"] = p.at_bound;
    j["parameters"][p.name] = e;
  }
  j["evaluations_simulated"] = r.evaluations_simulated;
  j["evaluations_cached"] = r.evaluations_cached;
  j["misfit"] = r.misfit;
  j["misfit_surrogate"] = r.surrogate_misfit;
  j["misfit_threshold"] = r.misfit_threshold;
  j["misfit_note"] = "chi^2 = sum(((simulated - measured)/sigma)^2) at the check evaluation; the threshold is its expectation "
                     "at the true parameters, sum over targets of (1 + noise_sd^2/sigma^2), a target profiled by a linear parameter "
                     "counting (n - 1)/n of that (n = targets of that parameter)";
  j["residuals"] = json::object();
  for (const auto& t : r.residuals) {
    j["residuals"][t.name] = {{"experiment", t.experiment}, {"field", t.field}, {"unit", t.unit}, {"measured", t.measured},
                              {"sigma", t.sigma}, {"noise_sd", t.noise_sd}, {"simulated", t.simulated}, {"surrogate", t.surrogate},
                              {"surrogate_sd", t.surrogate_sd}, {"normalised_residual", t.residual}};
  }
  j["stop_reason"] = r.stop_reason;
  json corr = json::array();
  for (Eigen::Index i = 0; i < r.correlations.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index k = 0; k < r.correlations.cols(); ++k) row.push_back(r.correlations(i, k));
    corr.push_back(row);
  }
  j["correlations"] = {{"parameters", r.correlation_names}, {"matrix", corr}, {"covariance_note", r.covariance_note}};
  if (r.ridge.present) {
    json dir = json::object();
    for (size_t k = 0; k < r.correlation_names.size() && k < r.ridge.direction.size(); ++k) dir[r.correlation_names[k]] = r.ridge.direction[k];
    j["ridge"] = {{"parameters", r.ridge.parameters}, {"direction", dir},
                  {"direction_note", "unit vector in parameter coordinates scaled by each search range"},
                  {"condition_number", std::isfinite(r.ridge.condition_number) ? json(r.ridge.condition_number) : json("inf")},
                  {"max_abs_correlation", r.ridge.max_abs_correlation}, {"breaker", r.ridge.breaker}};
  } else {
    j["ridge"] = nullptr;
  }
  j["check_evaluation"] = r.check_evaluation;
  j["fidelity"] = r.fidelity;
  j["misfit_history"] = r.misfit_history;
  return j;
}

}  // namespace regocal
