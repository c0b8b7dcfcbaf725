#include "engine/wear/wear_map_svg.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace regocal {

namespace {

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '&') o += "&amp;";
    else if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

// Viridis sampled at 5 points, linearly interpolated: perceptually ordered, readable in greyscale.
std::string colour(double f) {
  static const double stops[5][3] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  f = std::clamp(std::isfinite(f) ? f : 0.0, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(f));
  const double w = f - i;
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x",
                static_cast<int>(std::lround(stops[i][0] + w * (stops[i + 1][0] - stops[i][0]))),
                static_cast<int>(std::lround(stops[i][1] + w * (stops[i + 1][1] - stops[i][1]))),
                static_cast<int>(std::lround(stops[i][2] + w * (stops[i + 1][2] - stops[i][2]))));
  return buf;
}

// 1-2-5 step giving about `target` ticks over `span`.
double nice_step(double span, int target) {
  if (!(span > 0)) return 1;
  const double raw = span / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double m = raw / p;
  return (m < 1.5 ? 1 : (m < 3.5 ? 2 : (m < 7.5 ? 5 : 10))) * p;
}

std::string fmt(double v) {
  if (std::abs(v) < 1e-12) v = 0;
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

// Pixel coordinates: fixed 2 decimals whatever the picture size.
std::string px(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

// The picture basis (u right, v up) with u x v = a for a unit view axis a; named coordinate axes
// when a is axis-aligned.
struct PictureBasis {
  Vec3 u, v;
  std::string u_label = "u", v_label = "v";
};

PictureBasis picture_basis(const Vec3& a) {
  PictureBasis b;
  const char* names = "xyz";
  int aligned = -1;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(std::abs(a[i]) - 1.0) < 1e-12) aligned = i;
  }
  if (aligned >= 0) {
    const bool pos = a[aligned] > 0;
    int iu = pos ? (aligned + 1) % 3 : (aligned + 2) % 3;
    int iv = pos ? (aligned + 2) % 3 : (aligned + 1) % 3;
    b.u = Vec3{iu == 0 ? 1.0 : 0.0, iu == 1 ? 1.0 : 0.0, iu == 2 ? 1.0 : 0.0};
    b.v = Vec3{iv == 0 ? 1.0 : 0.0, iv == 1 ? 1.0 : 0.0, iv == 2 ? 1.0 : 0.0};
    b.u_label = std::string(1, names[iu]);
    b.v_label = std::string(1, names[iv]);
  } else {
    const Vec3 helper = std::abs(a.z) < 0.9 ? Vec3{0, 0, 1} : Vec3{1, 0, 0};
    b.u = cross(helper, a);
    b.u = b.u / norm(b.u);
    b.v = cross(a, b.u);
  }
  return b;
}

// The triangles the viewer sees, farthest first (painter's algorithm).
std::vector<int> shown_triangles(const TriangleMesh& mesh, const Vec3& a, bool front_facing_only) {
  std::vector<int> shown;
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    if (!front_facing_only || dot(mesh.normals[t], a) > 0) shown.push_back(t);
  }
  auto centroid_depth = [&](int t) {
    const auto& tri = mesh.triangles[t];
    return dot(mesh.vertices[tri[0]] + mesh.vertices[tri[1]] + mesh.vertices[tri[2]], a);
  };
  std::stable_sort(shown.begin(), shown.end(), [&](int p, int q) { return centroid_depth(p) < centroid_depth(q); });
  return shown;
}

// Where the picture goes on the page: the extent of the shown triangles in (u, v) and the scale,
// px per m, equal on both axes (true shape); a tall picture is capped at 3x the plot width.
struct PictureFrame {
  double umin = INFINITY, umax = -INFINITY, vmin = INFINITY, vmax = -INFINITY;
  double dmax_m = 0;  // deepest shown triangle
  double scale_px_m = 0, height_px = 0;
  static constexpr double left = 90, right = 150, top = 50, bottom = 70;
  double X(double u) const { return left + (u - umin) * scale_px_m; }
  double Y(double v) const { return top + (vmax - v) * scale_px_m; }
};

PictureFrame picture_frame(const TriangleMesh& mesh, const std::vector<int>& shown, const std::vector<double>& depth,
                           const PictureBasis& b, int width_px) {
  PictureFrame f;
  for (int t : shown) {
    for (int k = 0; k < 3; ++k) {
      const Vec3& p = mesh.vertices[mesh.triangles[t][k]];
      f.umin = std::min(f.umin, dot(p, b.u)); f.umax = std::max(f.umax, dot(p, b.u));
      f.vmin = std::min(f.vmin, dot(p, b.v)); f.vmax = std::max(f.vmax, dot(p, b.v));
    }
    f.dmax_m = std::max(f.dmax_m, depth[t]);
  }
  if (shown.empty()) f.umin = f.vmin = 0, f.umax = f.vmax = 1;
  const double uspan = std::max(f.umax - f.umin, 1e-12), vspan = std::max(f.vmax - f.vmin, 1e-12);
  const double plot_w = width_px - f.left - f.right;
  f.scale_px_m = std::min(plot_w / uspan, 3.0 * plot_w / vspan);
  f.height_px = f.top + vspan * f.scale_px_m + f.bottom;
  return f;
}

void write_triangles(std::ostream& out, const TriangleMesh& mesh, const std::vector<int>& shown,
                     const std::vector<double>& depth, const PictureBasis& b, const PictureFrame& f) {
  for (int t : shown) {
    const std::string c = colour(f.dmax_m > 0 ? depth[t] / f.dmax_m : 0.0);
    out << "<polygon points=\"";
    for (int k = 0; k < 3; ++k) {
      const Vec3& p = mesh.vertices[mesh.triangles[t][k]];
      out << px(f.X(dot(p, b.u))) << ',' << px(f.Y(dot(p, b.v))) << (k < 2 ? " " : "");
    }
    out << "\" fill=\"" << c << "\" stroke=\"" << c << "\"/>\n";
  }
}

// Axes with ticks in mm, and their labels.
void write_axes(std::ostream& out, const PictureBasis& b, const PictureFrame& f) {
  const double x0 = f.X(f.umin), x1 = f.X(f.umax), y0 = f.Y(f.vmin), y1 = f.Y(f.vmax);
  out << "<g stroke=\"black\" fill=\"none\"><rect x=\"" << fmt(x0) << "\" y=\"" << fmt(y1)
      << "\" width=\"" << fmt(x1 - x0) << "\" height=\"" << fmt(y0 - y1) << "\"/></g>\n";
  auto ticks = [&](double lo_m, double hi_m, bool horizontal) {
    const double step = nice_step((hi_m - lo_m) * 1e3, 5);
    for (double mm = std::ceil(lo_m * 1e3 / step) * step; mm <= hi_m * 1e3 + 1e-9 * step; mm += step) {
      if (horizontal) {
        const double x = f.X(mm * 1e-3);
        out << "<line x1=\"" << fmt(x) << "\" y1=\"" << fmt(y0) << "\" x2=\"" << fmt(x) << "\" y2=\""
            << fmt(y0 + 6) << "\" stroke=\"black\"/><text x=\"" << fmt(x) << "\" y=\"" << fmt(y0 + 20)
            << "\" text-anchor=\"middle\">" << fmt(mm) << "</text>\n";
      } else {
        const double y = f.Y(mm * 1e-3);
        out << "<line x1=\"" << fmt(x0 - 6) << "\" y1=\"" << fmt(y) << "\" x2=\"" << fmt(x0) << "\" y2=\""
            << fmt(y) << "\" stroke=\"black\"/><text x=\"" << fmt(x0 - 9) << "\" y=\"" << fmt(y + 4)
            << "\" text-anchor=\"end\">" << fmt(mm) << "</text>\n";
      }
    }
  };
  ticks(f.umin, f.umax, true);
  ticks(f.vmin, f.vmax, false);
  out << "<text x=\"" << fmt((x0 + x1) / 2) << "\" y=\"" << fmt(y0 + 45) << "\" text-anchor=\"middle\">"
      << b.u_label << " [mm]</text>\n";
  out << "<text x=\"" << fmt(x0 - 60) << "\" y=\"" << fmt((y0 + y1) / 2) << "\" text-anchor=\"middle\" "
      << "transform=\"rotate(-90 " << fmt(x0 - 60) << ' ' << fmt((y0 + y1) / 2) << ")\">" << b.v_label
      << " [mm]</text>\n";
}

// Colour bar, depth in um.
void write_colour_bar(std::ostream& out, const PictureFrame& f, int width_px) {
  const double y0 = f.Y(f.vmin), y1 = f.Y(f.vmax);
  const double bx = width_px - f.right + 30, bw = 20, by = y1, bh = std::max(y0 - y1, 60.0);
  out << "<defs><linearGradient id=\"wearbar\" x1=\"0\" y1=\"1\" x2=\"0\" y2=\"0\">\n";
  for (int i = 0; i <= 4; ++i) {
    out << "<stop offset=\"" << fmt(i / 4.0) << "\" stop-color=\"" << colour(i / 4.0) << "\"/>\n";
  }
  out << "</linearGradient></defs>\n<rect x=\"" << fmt(bx) << "\" y=\"" << fmt(by) << "\" width=\"" << bw
      << "\" height=\"" << fmt(bh) << "\" fill=\"url(#wearbar)\" stroke=\"black\"/>\n";
  const double dmax_um = f.dmax_m * 1e6;
  for (int i = 0; i <= 4; ++i) {
    const double y = by + bh * (1 - i / 4.0);
    out << "<text x=\"" << fmt(bx + bw + 5) << "\" y=\"" << fmt(y + 4) << "\">" << fmt(dmax_um * i / 4.0)
        << "</text>\n";
  }
  out << "<text x=\"" << fmt(bx + bw / 2) << "\" y=\"" << fmt(by - 10)
      << "\" text-anchor=\"middle\">wear depth [&#181;m]</text>\n</svg>\n";
}

}  // namespace

void write_wear_map_svg(const std::string& path, const TriangleMesh& mesh, const WearState& wear,
                        const WearMapOptions& opt) {
  const double alen = norm(opt.view_axis);
  if (!(alen > 0) || !is_finite(opt.view_axis)) throw ConfigError("view_axis", "must be a non-zero finite vector");
  if (opt.width_px < 200 || opt.width_px > 10000) {
    throw ConfigError("width_px", "must be in [200, 10000], got " + std::to_string(opt.width_px));
  }
  if (wear.vertex_depth_m.size() != mesh.vertices.size()) {
    throw std::invalid_argument("write_wear_map_svg: wear state does not match mesh '" + mesh.name + "'");
  }
  const Vec3 a = opt.view_axis / alen;
  const PictureBasis basis = picture_basis(a);
  const std::vector<double> depth = triangle_wear_depth_m(mesh, wear);
  const std::vector<int> shown = shown_triangles(mesh, a, opt.front_facing_only);
  const PictureFrame frame = picture_frame(mesh, shown, depth, basis, opt.width_px);

  std::ofstream out(path);
  if (!out) throw std::runtime_error("SVG file '" + path + "': cannot open for writing");
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << opt.width_px << "\" height=\""
      << fmt(frame.height_px) << "\" viewBox=\"0 0 " << opt.width_px << ' ' << fmt(frame.height_px) << "\" "
      << "font-family=\"sans-serif\" font-size=\"13\">\n"
      << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  const std::string title = opt.title.empty() ? "wear depth of " + mesh.name : opt.title;
  out << "<text x=\"" << fmt(opt.width_px / 2.0) << "\" y=\"28\" text-anchor=\"middle\" font-size=\"16\">"
      << xml_escape(title) << "</text>\n<g stroke-width=\"0.4\">\n";
  write_triangles(out, mesh, shown, depth, basis, frame);
  out << "</g>\n";
  write_axes(out, basis, frame);
  write_colour_bar(out, frame, opt.width_px);
  out.flush();
  if (!out) throw std::runtime_error("SVG file '" + path + "': write failed");
}

}  // namespace regocal
