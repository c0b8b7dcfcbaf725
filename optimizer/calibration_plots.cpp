#include "optimizer/calibration_plots.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "engine/io/svg_plot.hpp"

namespace regocal {

namespace {
std::string file_safe(std::string s) {
  for (char& c : s) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return s;
}
}  // namespace

std::vector<std::string> write_calibration_plots(const CalibrationResult& r, const JobSpec& spec, const std::string& dir) {
  namespace fs = std::filesystem;
  std::vector<std::string> written;
  auto out = [&](const std::string& name) {
    written.push_back(name);
    return (fs::path(dir) / name).string();
  };

  // 1. Misfit per evaluation and the best so far.
  {
    Plot p;
    p.title = spec.name + ": misfit per DEM evaluation";
    p.x_label = "evaluation";
    p.y_label = "chi^2";
    p.log_y = true;
    PlotSeries each{"evaluated", {}, {}, {}, "", false, true, false};
    PlotSeries best{"best so far", {}, {}, {}, "", true, false, false};
    double b = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < r.misfit_history.size(); ++i) {
      double m = std::max(r.misfit_history[i], 1e-12);
      b = std::min(b, m);
      each.x.push_back(static_cast<double>(i + 1));
      each.y.push_back(m);
      best.x.push_back(static_cast<double>(i + 1));
      best.y.push_back(b);
    }
    PlotSeries thr{"threshold", {1.0, std::max<double>(2.0, static_cast<double>(r.misfit_history.size()))},
                   {r.misfit_threshold, r.misfit_threshold}, {}, "", true, false, true};
    p.series = {each, best, thr};
    write_svg(p, out("misfit.svg"));
  }

  // 2. Measured vs simulated, normalised by sigma so targets of any unit share one axis.
  {
    Plot p;
    p.title = spec.name + ": targets (value / measured)";
    p.x_label = "target index";
    p.y_label = "value / measured";
    PlotSeries measured{"measured +- sigma", {}, {}, {}, "", false, true, false};
    PlotSeries simulated{"DEM at optimum +- noise", {}, {}, {}, "", false, true, false};
    PlotSeries surrogate{"surrogate +- sd", {}, {}, {}, "", false, true, false};
    for (size_t j = 0; j < r.residuals.size(); ++j) {
      const auto& t = r.residuals[j];
      double scale = t.measured != 0.0 ? std::abs(t.measured) : 1.0;
      double x = static_cast<double>(j + 1);
      measured.x.push_back(x);
      measured.y.push_back(t.measured / scale);
      measured.y_error.push_back(t.sigma / scale);
      simulated.x.push_back(x + 0.1);
      simulated.y.push_back(t.simulated / scale);
      simulated.y_error.push_back(t.noise_sd * std::abs(r.linear_scale[j]) / scale);
      surrogate.x.push_back(x + 0.2);
      surrogate.y.push_back(t.surrogate / scale);
      surrogate.y_error.push_back(t.surrogate_sd / scale);
    }
    p.series = {measured, simulated, surrogate};
    write_svg(p, out("targets.svg"));
  }

  // 3. Surrogate slices through the optimum, one per (target, searched parameter).
  const int d = static_cast<int>(r.searched.size());
  if (d == 0 || r.surrogates.empty()) return written;
  Eigen::VectorXd u_opt(d);
  for (int k = 0; k < d; ++k) u_opt(k) = to_unit(spec.parameters[static_cast<size_t>(r.searched[static_cast<size_t>(k)])],
                                                 r.parameters[static_cast<size_t>(r.searched[static_cast<size_t>(k)])].value);
  for (size_t j = 0; j < r.surrogates.size(); ++j) {
    const auto& t = spec.targets[j];
    for (int k = 0; k < d; ++k) {
      const auto& ps = spec.parameters[static_cast<size_t>(r.searched[static_cast<size_t>(k)])];
      Plot p;
      p.title = t.name + " vs " + ps.name + " (others at the optimum)";
      p.x_label = ps.name + " [" + ps.unit + "]";
      p.y_label = t.field + " [" + t.unit + "] at reference linear parameters";
      p.log_x = ps.log_scale;
      PlotSeries mean{"surrogate mean", {}, {}, {}, "", true, false, false};
      PlotSeries lo{"-2 sd", {}, {}, {}, "", true, false, true};
      PlotSeries hi{"+2 sd", {}, {}, {}, "", true, false, true};
      for (int i = 0; i <= 80; ++i) {
        Eigen::VectorXd u = u_opt;
        u(k) = i / 80.0;
        auto pr = r.surrogates[j].predict(u);
        double x = from_unit(ps, u(k)), sd = std::sqrt(pr.variance);
        mean.x.push_back(x);
        mean.y.push_back(pr.mean);
        lo.x.push_back(x);
        lo.y.push_back(pr.mean - 2 * sd);
        hi.x.push_back(x);
        hi.y.push_back(pr.mean + 2 * sd);
      }
      PlotSeries dem{"DEM evaluations", {}, {}, {}, "", false, true, false};
      for (Eigen::Index i = 0; i < r.points.rows(); ++i) {
        dem.x.push_back(r.points(i, k));
        dem.y.push_back(r.outputs(i, static_cast<Eigen::Index>(j)));
      }
      double scale = r.linear_scale[j] != 0.0 ? r.linear_scale[j] : 1.0;
      PlotSeries target{"measured (at reference k)", {from_unit(ps, 0.0), from_unit(ps, 1.0)},
                        {t.value / scale, t.value / scale}, {}, "", true, false, true};
      p.series = {mean, lo, hi, dem, target};
      write_svg(p, out("slice_" + file_safe(t.name) + "_" + file_safe(ps.name) + ".svg"));
    }
  }
  return written;
}

}  // namespace regocal
