#include "engine/readout/heap_output.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "engine/io/svg_plot.hpp"

namespace regocal {

namespace {

std::string degrees(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f deg", v);
  return buf;
}

PlotSeries line_series(const std::string& label, const FittedLine& l, const std::string& color, bool dashed) {
  PlotSeries s;
  s.label = label;
  s.color = color;
  s.dashed = dashed;
  if (l.points >= 2) {
    s.x = {l.radius_min_m, l.radius_max_m};
    s.y = {l.intercept_m + l.slope * l.radius_min_m, l.intercept_m + l.slope * l.radius_max_m};
  }
  return s;
}

}  // namespace

void write_heap_profile_csv(const std::string& path, const ReposeReadout& r) {
  std::ostringstream o;
  o.precision(9);
  o << "radius_m,height_m,min_height_m,max_height_m,sectors\n";
  for (size_t k = 0; k < r.profile_radius_m.size(); ++k)
    o << r.profile_radius_m[k] << ',' << r.profile_height_m[k] << ',' << r.profile_min_m[k] << ','
      << r.profile_max_m[k] << ',' << r.profile_sectors[k] << '\n';
  write_text_file(path, o.str());
}

void write_heap_svg(const std::string& path, const HeapParticles& p, const ReposeReadout& r) {
  Plot plot;
  plot.title = "Heap side view: " + std::to_string(r.particle_count) + " particles" +
               (r.valid ? std::string() : " (not valid: " + r.reason + ")");
  plot.x_label = "radius from heap axis [m]";
  plot.y_label = "height above plate [m]";
  plot.equal_aspect = true;
  plot.width_px = 960;
  plot.height_px = 560;

  PlotSeries dots;
  dots.label = "particle tops";
  dots.color = "#bbbbbb";
  dots.line = false;
  dots.markers = true;
  const size_t n = p.size(), stride = std::max<size_t>(1, (n + 3999) / 4000);
  const double plate = r.plate_z_m;
  for (size_t i = 0; i < n; i += stride) {
    dots.x.push_back(std::hypot(p.x_m[i] - r.axis_x_m, p.y_m[i] - r.axis_y_m));
    dots.y.push_back(p.z_m[i] + p.radius_m[i] - plate);
  }
  plot.series.push_back(dots);

  PlotSeries lo{"envelope min over sectors", r.profile_radius_m, r.profile_min_m, {}, "#9ecae1"};
  PlotSeries hi{"envelope max over sectors", r.profile_radius_m, r.profile_max_m, {}, "#9ecae1"};
  lo.dashed = hi.dashed = true;
  PlotSeries env{"sector-averaged envelope", r.profile_radius_m, r.profile_height_m, {}, "#1f77b4"};
  plot.series.push_back(lo);
  plot.series.push_back(hi);
  plot.series.push_back(env);
  plot.series.push_back(line_series("bottom fit " + degrees(r.bottom_deg), r.bottom_line, "#d62728", false));
  plot.series.push_back(line_series("top fit " + degrees(r.top_deg), r.top_line, "#2ca02c", false));
  PlotSeries cone{"h/r cone " + degrees(r.h_over_r_deg), {0.0, r.base_radius_m}, {r.heap_height_m, r.base_level_m}, {},
                  "#000000"};
  cone.dashed = true;
  plot.series.push_back(cone);
  plot.series.push_back(line_series("side left " + degrees(r.side_left_deg), r.side_left_line, "#ff7f0e", true));
  plot.series.push_back(line_series("side right " + degrees(r.side_right_deg), r.side_right_line, "#9467bd", true));
  plot.series.push_back(line_series("whole-surface cone " + degrees(r.surface_cone_deg), r.surface_cone_line, "#8c564b", false));
  write_svg(plot, path);
}

}  // namespace regocal
