#include "engine/io/svg_plot.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace regocal {

namespace {

const char* kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"};

std::string escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string num(double v, int precision = 4) {
  std::ostringstream s;
  s.precision(precision);
  s << v;
  return s.str();
}

// "Nice" tick positions covering [lo, hi] (1-2-5 steps).
std::vector<double> ticks(double lo, double hi, int target = 6) {
  std::vector<double> t;
  double span = hi - lo;
  if (!(span > 0)) return {lo};
  double raw = span / target;
  double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  }
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

struct Axis {
  double lo = 0, hi = 1;
  bool log = false;
  double map(double v, double p0, double p1) const {
    double a = log ? std::log10(v) : v;
    return p0 + (a - lo) / (hi - lo) * (p1 - p0);
  }
};

void expand(Axis& a) {
  if (!(a.hi > a.lo)) {
    double c = std::isfinite(a.lo) ? a.lo : 0.0;
    a.lo = c - 0.5;
    a.hi = c + 0.5;
    return;
  }
  double pad = 0.04 * (a.hi - a.lo);
  a.lo -= pad;
  a.hi += pad;
}

}  // namespace

std::string render_svg(const Plot& plot) {
  const double W = plot.width_px, H = plot.height_px;
  const double left = 80, right = 20 + (plot.series.size() > 1 ? 160 : 0), top = 40, bottom = 60;
  Axis ax{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(), plot.log_x};
  Axis ay{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(), plot.log_y};
  auto usable = [&](double x, double y) {
    return std::isfinite(x) && std::isfinite(y) && (!plot.log_x || x > 0) && (!plot.log_y || y > 0);
  };
  for (const auto& s : plot.series) {
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!usable(s.x[i], s.y[i])) continue;
      double x = plot.log_x ? std::log10(s.x[i]) : s.x[i];
      double err = i < s.y_error.size() && std::isfinite(s.y_error[i]) ? s.y_error[i] : 0.0;
      double y0 = s.y[i] - err, y1 = s.y[i] + err;
      if (plot.log_y) {
        y0 = std::log10(std::max(y0, s.y[i] * 1e-3));
        y1 = std::log10(y1);
      }
      ax.lo = std::min(ax.lo, x);
      ax.hi = std::max(ax.hi, x);
      ay.lo = std::min(ay.lo, y0);
      ay.hi = std::max(ay.hi, y1);
    }
  }
  if (!std::isfinite(ax.lo)) ax = Axis{0, 1, plot.log_x};
  if (!std::isfinite(ay.lo)) ay = Axis{0, 1, plot.log_y};
  expand(ax);
  expand(ay);
  double px0 = left, px1 = W - right, py0 = H - bottom, py1 = top;
  if (plot.equal_aspect && !plot.log_x && !plot.log_y) {
    // Grow the shorter data range so one metre is the same length on both axes.
    double sx = (ax.hi - ax.lo) / (px1 - px0), sy = (ay.hi - ay.lo) / (py0 - py1);
    if (sx > sy) {
      double c = 0.5 * (ay.lo + ay.hi), h = 0.5 * sx * (py0 - py1);
      ay.lo = c - h;
      ay.hi = c + h;
    } else {
      double c = 0.5 * (ax.lo + ax.hi), h = 0.5 * sy * (px1 - px0);
      ax.lo = c - h;
      ax.hi = c + h;
    }
  }
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" viewBox=\"0 0 " << W << " " << H
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  o << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << W / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">" << escape(plot.title) << "</text>\n";
  o << "<rect x=\"" << px0 << "\" y=\"" << py1 << "\" width=\"" << px1 - px0 << "\" height=\"" << py0 - py1
    << "\" fill=\"none\" stroke=\"#333\"/>\n";
  for (double t : ticks(ax.lo, ax.hi)) {
    double p = px0 + (t - ax.lo) / (ax.hi - ax.lo) * (px1 - px0);
    o << "<line x1=\"" << p << "\" y1=\"" << py0 << "\" x2=\"" << p << "\" y2=\"" << py1 << "\" stroke=\"#ddd\"/>";
    o << "<text x=\"" << p << "\" y=\"" << py0 + 16 << "\" text-anchor=\"middle\">" << num(plot.log_x ? std::pow(10, t) : t)
      << "</text>\n";
  }
  for (double t : ticks(ay.lo, ay.hi)) {
    double p = py0 + (t - ay.lo) / (ay.hi - ay.lo) * (py1 - py0);
    o << "<line x1=\"" << px0 << "\" y1=\"" << p << "\" x2=\"" << px1 << "\" y2=\"" << p << "\" stroke=\"#ddd\"/>";
    o << "<text x=\"" << px0 - 6 << "\" y=\"" << p + 4 << "\" text-anchor=\"end\">" << num(plot.log_y ? std::pow(10, t) : t)
      << "</text>\n";
  }
  o << "<text x=\"" << (px0 + px1) / 2 << "\" y=\"" << H - 18 << "\" text-anchor=\"middle\">" << escape(plot.x_label) << "</text>\n";
  o << "<text transform=\"translate(18," << (py0 + py1) / 2 << ") rotate(-90)\" text-anchor=\"middle\">" << escape(plot.y_label)
    << "</text>\n";
  o << "<clipPath id=\"area\"><rect x=\"" << px0 << "\" y=\"" << py1 << "\" width=\"" << px1 - px0 << "\" height=\"" << py0 - py1
    << "\"/></clipPath>\n<g clip-path=\"url(#area)\">\n";
  Axis mx{ax.lo, ax.hi, false}, my{ay.lo, ay.hi, false};
  auto X = [&](double v) { return mx.map(plot.log_x ? std::log10(v) : v, px0, px1); };
  auto Y = [&](double v) { return my.map(plot.log_y ? std::log10(v) : v, py0, py1); };
  for (size_t k = 0; k < plot.series.size(); ++k) {
    const auto& s = plot.series[k];
    std::string color = s.color.empty() ? kPalette[k % 8] : s.color;
    if (s.line) {
      o << "<polyline fill=\"none\" stroke=\"" << color << "\" stroke-width=\"1.8\"" << (s.dashed ? " stroke-dasharray=\"6,4\"" : "")
        << " points=\"";
      for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
        if (usable(s.x[i], s.y[i])) o << X(s.x[i]) << "," << Y(s.y[i]) << " ";
      o << "\"/>\n";
    }
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!usable(s.x[i], s.y[i])) continue;
      if (i < s.y_error.size() && s.y_error[i] > 0) {
        double lo = plot.log_y ? std::max(s.y[i] - s.y_error[i], s.y[i] * 1e-3) : s.y[i] - s.y_error[i];
        o << "<line x1=\"" << X(s.x[i]) << "\" y1=\"" << Y(lo) << "\" x2=\"" << X(s.x[i]) << "\" y2=\"" << Y(s.y[i] + s.y_error[i])
          << "\" stroke=\"" << color << "\"/>\n";
      }
      if (s.markers) o << "<circle cx=\"" << X(s.x[i]) << "\" cy=\"" << Y(s.y[i]) << "\" r=\"3\" fill=\"" << color << "\"/>\n";
    }
  }
  o << "</g>\n";
  if (plot.series.size() > 1) {
    double ly = py1 + 10;
    for (size_t k = 0; k < plot.series.size(); ++k) {
      const auto& s = plot.series[k];
      std::string color = s.color.empty() ? kPalette[k % 8] : s.color;
      o << "<rect x=\"" << px1 + 12 << "\" y=\"" << ly - 9 << "\" width=\"14\" height=\"10\" fill=\"" << color << "\"/>";
      o << "<text x=\"" << px1 + 32 << "\" y=\"" << ly << "\">" << escape(s.label) << "</text>\n";
      ly += 18;
    }
  }
  o << "</svg>\n";
  return o.str();
}

std::string render_svg(const HeatMap& map) {
  const size_t rows = map.row_labels.size(), cols = map.column_labels.size();
  const double cell = 56, left = 150, top = 110;
  const double W = left + cols * cell + 40, H = top + rows * cell + 40;
  double vmax = 0;
  for (const auto& r : map.values)
    for (double v : r)
      if (std::isfinite(v)) vmax = std::max(vmax, std::abs(v));
  if (vmax == 0) vmax = 1;
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  o << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << W / 2 << "\" y=\"20\" text-anchor=\"middle\" font-size=\"15\">" << escape(map.title) << "</text>\n";
  o << "<text x=\"" << W / 2 << "\" y=\"38\" text-anchor=\"middle\">" << escape(map.value_label) << "</text>\n";
  for (size_t c = 0; c < cols; ++c)
    o << "<text transform=\"translate(" << left + c * cell + cell / 2 << "," << top - 6 << ") rotate(-45)\">" << escape(map.column_labels[c])
      << "</text>\n";
  for (size_t r = 0; r < rows; ++r) {
    o << "<text x=\"" << left - 6 << "\" y=\"" << top + r * cell + cell / 2 + 4 << "\" text-anchor=\"end\">" << escape(map.row_labels[r])
      << "</text>\n";
    for (size_t c = 0; c < cols; ++c) {
      double v = r < map.values.size() && c < map.values[r].size() ? map.values[r][c] : NAN;
      std::string fill = "#eeeeee";
      if (std::isfinite(v)) {
        double t = std::min(1.0, std::abs(v) / vmax);
        int shade = static_cast<int>(255 * (1 - 0.85 * t));
        std::ostringstream f;
        if (map.diverging && v > 0)
          f << "rgb(255," << shade << "," << shade << ")";
        else
          f << "rgb(" << shade << "," << shade << ",255)";
        fill = f.str();
      }
      o << "<rect x=\"" << left + c * cell << "\" y=\"" << top + r * cell << "\" width=\"" << cell << "\" height=\"" << cell
        << "\" fill=\"" << fill << "\" stroke=\"white\"/>";
      if (std::isfinite(v))
        o << "<text x=\"" << left + c * cell + cell / 2 << "\" y=\"" << top + r * cell + cell / 2 + 4 << "\" text-anchor=\"middle\">"
          << num(v, 3) << "</text>";
      o << "\n";
    }
  }
  o << "</svg>\n";
  return o.str();
}

void write_text_file(const std::string& path, const std::string& content) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write file '" + path + "'");
  out << content;
  if (!out) throw std::runtime_error("failed writing file '" + path + "'");
}

void write_svg(const Plot& plot, const std::string& path) { write_text_file(path, render_svg(plot)); }
void write_svg(const HeatMap& map, const std::string& path) { write_text_file(path, render_svg(map)); }

}  // namespace regocal
