#include "engine/readout/repose_angle.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "engine/config/config_reader.hpp"

namespace regocal {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadToDeg = 180.0 / kPi;
// Upper edge of the foot band used to read the base radius (fraction of the height span): low
// enough to stay on the lower slope, wide enough to hold 2-3 bins per sector on small heaps.
constexpr double kFootBandHigh = 0.35;
// Default half-width of the side cut as a fraction of the base radius: the slab of flank whose
// outline a side photograph shows. Grains are placed by radial distance, so the width does not
// bend the profile; it only sets how many grains each side's fit rests on. Measured on synthetic
// cones 40 grain radii wide (40 heaps each at 25/35/45 deg), sd of a side angle: 0.53/0.36/0.23 deg
// with a cut four diameters wide, 0.33/0.23/0.13 deg at half the base radius, and no bias either way.
constexpr double kSideHalfWidthBaseRadii = 0.5;

struct Point {
  double radius_m, height_m, weight;
};

// Weighted least squares of height on radius. Fewer than two distinct radii leave no slope to
// measure: slope 0 (angle 0) at the mean height, never NaN.
FittedLine fit_line(const std::vector<Point>& pts) {
  FittedLine line;
  double sw = 0, sr = 0, sh = 0;
  line.radius_min_m = std::numeric_limits<double>::infinity();
  line.radius_max_m = -std::numeric_limits<double>::infinity();
  for (const auto& p : pts) {
    sw += p.weight;
    sr += p.weight * p.radius_m;
    sh += p.weight * p.height_m;
    line.radius_min_m = std::min(line.radius_min_m, p.radius_m);
    line.radius_max_m = std::max(line.radius_max_m, p.radius_m);
  }
  line.points = static_cast<int>(pts.size());
  if (pts.empty() || !(sw > 0)) {
    line.radius_min_m = line.radius_max_m = 0.0;
    return line;
  }
  double mr = sr / sw, mh = sh / sw, srr = 0, srh = 0;
  for (const auto& p : pts) {  // centred sums: no cancellation for heaps far from the origin
    srr += p.weight * (p.radius_m - mr) * (p.radius_m - mr);
    srh += p.weight * (p.radius_m - mr) * (p.height_m - mh);
  }
  double spread = line.radius_max_m - line.radius_min_m;
  if (pts.size() >= 2 && srr > 1e-12 * sw * spread * spread && spread > 0) line.slope = srh / srr;
  line.intercept_m = mh - line.slope * mr;
  line.angle_deg = std::atan(-line.slope) * kRadToDeg;
  return line;
}

// Points whose height lies in [b + lo * span, b + hi * span] and at least `floor_m` above b; all
// points when the heap is flat.
std::vector<Point> band(const std::vector<Point>& pts, double base, double span, double lo, double hi, bool flat,
                        double floor_m = 0.0) {
  if (flat) return pts;
  std::vector<Point> out;
  for (const auto& p : pts) {
    double f = (p.height_m - base) / span;
    if (f >= lo && f <= hi && p.height_m - base >= floor_m) out.push_back(p);
  }
  return out;
}

// The slope of a height band. Selecting envelope points by their own height truncates the
// roughness at the band's edges: a point whose noise lifts it across the lower edge enters, its
// twin pushed below leaves, so the fitted line tilts. So the height band only locates the slope: a
// first line through the points selected by height gives the radii where the band's edges cross
// it, and the final line goes through every point between those radii, whatever its height. It
// needs a toe that really excludes the stepped foot (see toe_m): with a one-diameter toe it takes
// the whole sagging foot in and the bottom angle of synthetic 35 deg cones 40 grain radii wide read
// +0.44 deg (mean of 40) against +0.12 with height selection and -0.03 with both changes.
// Only called for tall heaps (span >= 7.5 diameters), which are never flat.
FittedLine fit_band(const std::vector<Point>& pts, double base, double span, double lo, double hi, double floor_m) {
  FittedLine first = fit_line(band(pts, base, span, lo, hi, false, floor_m));
  if (first.points < 2 || !(first.slope < 0)) return first;
  const double z_lo = base + std::max(lo * span, floor_m), z_hi = base + hi * span;
  if (!(z_hi > z_lo)) return first;
  const double r_outer = (z_lo - first.intercept_m) / first.slope, r_inner = (z_hi - first.intercept_m) / first.slope;
  std::vector<Point> by_radius;
  for (const auto& p : pts)
    if (p.radius_m >= r_inner && p.radius_m <= r_outer) by_radius.push_back(p);
  FittedLine second = fit_line(by_radius);
  return second.points >= 2 ? second : first;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// One envelope value per radial bin. kHighest: the highest particle top and that particle's
// radius (seed 4.4.2). kSurface: the mean top and mean radius of the exposed grains in the bin.
struct Envelope {
  bool highest;
  std::vector<double> best_top, best_radius, sum_top, sum_radius;
  std::vector<int> count;
  Envelope(size_t bins, bool highest_)
      : highest(highest_), best_top(bins, -std::numeric_limits<double>::infinity()), best_radius(bins, 0.0),
        sum_top(bins, 0.0), sum_radius(bins, 0.0), count(bins, 0) {}
  void add(size_t bin, double r, double t, bool exposed) {
    if (highest) {
      if (t > best_top[bin]) {
        best_top[bin] = t;
        best_radius[bin] = r;
        count[bin] = 1;
      }
    } else if (exposed) {
      sum_top[bin] += t;
      sum_radius[bin] += r;
      ++count[bin];
    }
  }
  bool has(size_t k) const { return count[k] > 0; }
  double top(size_t k) const { return highest ? best_top[k] : sum_top[k] / count[k]; }
  double radius(size_t k) const { return highest ? best_radius[k] : sum_radius[k] / count[k]; }
  std::vector<Point> points() const {
    std::vector<Point> p;
    for (size_t k = 0; k < count.size(); ++k)
      if (has(k)) p.push_back({radius(k), top(k), 1.0});
    return p;
  }
};

// Exposed grains: no higher grain whose centre lies within the mean of the two radii horizontally,
// i.e. the grain is the top of its stack as seen from above. Cell hashing by sorting keeps it
// O(N log N) and independent of how far stray grains lie from the heap.
std::vector<char> exposed_grains(const HeapParticles& p, const std::vector<double>& top) {
  const size_t n = p.size();
  double r_max = 0;
  for (double r : p.radius_m) r_max = std::max(r_max, r);
  const double cell = r_max;  // reach 0.5 (ri + rj) <= r_max: 3 x 3 cells suffice
  auto key = [](long long ix, long long iy) { return (ix << 32) ^ (iy & 0xffffffffLL); };
  std::vector<long long> cx(n), cy(n);
  std::vector<std::pair<long long, size_t>> sorted(n);
  for (size_t i = 0; i < n; ++i) {
    cx[i] = static_cast<long long>(std::floor(p.x_m[i] / cell));
    cy[i] = static_cast<long long>(std::floor(p.y_m[i] / cell));
    sorted[i] = {key(cx[i], cy[i]), i};
  }
  std::sort(sorted.begin(), sorted.end());
  std::vector<char> exposed(n, 1);
  for (size_t i = 0; i < n; ++i) {
    for (long long dx = -1; dx <= 1 && exposed[i]; ++dx) {
      for (long long dy = -1; dy <= 1 && exposed[i]; ++dy) {
        long long k = key(cx[i] + dx, cy[i] + dy);
        auto it = std::lower_bound(sorted.begin(), sorted.end(), std::make_pair(k, size_t{0}));
        for (; it != sorted.end() && it->first == k; ++it) {
          size_t j = it->second;
          if (j == i || !(top[j] > top[i])) continue;
          double reach = 0.5 * (p.radius_m[i] + p.radius_m[j]);
          double hx = p.x_m[j] - p.x_m[i], hy = p.y_m[j] - p.y_m[i];
          if (hx * hx + hy * hy < reach * reach) {
            exposed[i] = 0;
            break;
          }
        }
      }
    }
  }
  return exposed;
}

void check_particles(const HeapParticles& p) {
  size_t n = p.x_m.size();
  auto same = [&](const std::vector<double>& v, const char* name) {
    if (v.size() != n)
      throw ConfigError(std::string("particles.") + name,
                        "has " + std::to_string(v.size()) + " entries, x_m has " + std::to_string(n));
  };
  same(p.y_m, "y_m");
  same(p.z_m, "z_m");
  same(p.radius_m, "radius_m");
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p.x_m[i]) || !std::isfinite(p.y_m[i]) || !std::isfinite(p.z_m[i]))
      throw ConfigError("particles[" + std::to_string(i) + "]", "position must be finite (m)");
    if (!std::isfinite(p.radius_m[i]) || !(p.radius_m[i] > 0))
      throw ConfigError("particles[" + std::to_string(i) + "].radius_m", "must be a finite value in (0, inf) m");
  }
}

void check_options(const ReposeReadoutOptions& o) {
  auto finite = [](double v, const char* field) {
    if (!std::isfinite(v)) throw ConfigError(field, "must be finite");
  };
  finite(o.plate_z_m, "plate_z_m");
  finite(o.axis_x_m, "axis_x_m");
  finite(o.axis_y_m, "axis_y_m");
  finite(o.side_azimuth_deg, "side_azimuth_deg");
  if (o.sectors < 1 || o.sectors > 360) throw ConfigError("sectors", "must be in [1, 360]");
  if (!std::isfinite(o.bin_width_m) || o.bin_width_m < 0) throw ConfigError("bin_width_m", "must be in [0, inf) m (0 = one mean diameter)");
  if (!std::isfinite(o.side_half_width_m) || o.side_half_width_m < 0)
    throw ConfigError("side_half_width_m", "must be in [0, inf) m (0 = half the base radius)");
  auto fraction_pair = [](double lo, double hi, const char* lo_name, const char* hi_name) {
    if (!(lo >= 0 && lo <= 1)) throw ConfigError(lo_name, "must be in [0, 1]");
    if (!(hi >= 0 && hi <= 1)) throw ConfigError(hi_name, "must be in [0, 1]");
    if (!(lo < hi)) throw ConfigError(hi_name, std::string("must be greater than ") + lo_name);
  };
  fraction_pair(o.bottom_band_low, o.bottom_band_high, "bottom_band_low", "bottom_band_high");
  fraction_pair(o.top_band_low, o.top_band_high, "top_band_low", "top_band_high");
  fraction_pair(o.cone_band_low, o.cone_band_high, "cone_band_low", "cone_band_high");
  if (!(o.apex_radius_fraction > 0 && o.apex_radius_fraction <= 1))
    throw ConfigError("apex_radius_fraction", "must be in (0, 1]");
  if (o.min_particles < 1) throw ConfigError("min_particles", "must be in [1, inf)");
}

double finite_or_zero(double v, bool& bad) {
  if (std::isfinite(v)) return v;
  bad = true;
  return 0.0;
}

}  // namespace

ReposeReadoutOptions read_repose_readout_options(const FieldReader& r) {
  ReposeReadoutOptions o;
  const Range any;
  o.plate_z_m = r.number("plate_z_m", any, o.plate_z_m);
  o.axis_x_m = r.number("axis_x_m", any, o.axis_x_m);
  o.axis_y_m = r.number("axis_y_m", any, o.axis_y_m);
  o.axis_from_centroid = r.text("axis", {"given", "centroid"}, "given") == "centroid";
  o.envelope = r.text("envelope", {"surface", "highest"}, "surface") == "highest" ? ReposeEnvelope::kHighest
                                                                                     : ReposeEnvelope::kSurface;
  o.sectors = static_cast<int>(r.integer("sectors", 1, 360, o.sectors));
  o.bin_width_m = r.number("bin_width_m", closed(0.0, 1.0), o.bin_width_m);
  o.bottom_band_low = r.number("bottom_band_low", closed(0.0, 1.0), o.bottom_band_low);
  o.bottom_band_high = r.number("bottom_band_high", closed(0.0, 1.0), o.bottom_band_high);
  o.top_band_low = r.number("top_band_low", closed(0.0, 1.0), o.top_band_low);
  o.top_band_high = r.number("top_band_high", closed(0.0, 1.0), o.top_band_high);
  o.cone_band_low = r.number("cone_band_low", closed(0.0, 1.0), o.cone_band_low);
  o.cone_band_high = r.number("cone_band_high", closed(0.0, 1.0), o.cone_band_high);
  o.apex_radius_fraction = r.number("apex_radius_fraction", positive(1.0), o.apex_radius_fraction);
  o.side_half_width_m = r.number("side_half_width_m", closed(0.0, 1.0), o.side_half_width_m);
  o.side_azimuth_deg = r.number("side_azimuth_deg", closed(-360.0, 360.0), o.side_azimuth_deg);
  o.min_particles = static_cast<int>(r.integer("min_particles", 1, 1000000000, o.min_particles));
  if (!(o.bottom_band_low < o.bottom_band_high)) r.fail("bottom_band_high", "must be greater than bottom_band_low");
  if (!(o.top_band_low < o.top_band_high)) r.fail("top_band_high", "must be greater than top_band_low");
  if (!(o.cone_band_low < o.cone_band_high)) r.fail("cone_band_high", "must be greater than cone_band_low");
  r.finish();
  return o;
}

namespace {

// The heap in cylindrical coordinates about its axis, with the grains seen from above.
struct HeapFrame {
  double mean_radius_m = 0, bin_width_m = 0;
  std::vector<double> rho_m, top_m;  // per grain: distance from the axis, top above the plate
  std::vector<char> exposed;         // per grain: nothing higher stands over it
  size_t bins = 0;
};

// Axis (given or the volume centroid), radial bins, each grain's radius and top, exposed grains.
HeapFrame heap_frame(const HeapParticles& particles, const ReposeReadoutOptions& options, ReposeReadout& out) {
  const size_t n = particles.size();
  HeapFrame f;
  double volume = 0, cx = 0, cy = 0;
  for (size_t i = 0; i < n; ++i) {
    double r = particles.radius_m[i], v = r * r * r;  // volume up to 4 pi / 3
    f.mean_radius_m += r;
    volume += v;
    cx += v * particles.x_m[i];
    cy += v * particles.y_m[i];
  }
  f.mean_radius_m /= static_cast<double>(n);
  if (options.axis_from_centroid) {
    out.axis_x_m = cx / volume;
    out.axis_y_m = cy / volume;
  }
  f.bin_width_m = options.bin_width_m > 0 ? options.bin_width_m : 2.0 * f.mean_radius_m;
  out.bin_width_m = f.bin_width_m;
  f.rho_m.resize(n);
  f.top_m.resize(n);
  double rho_max = 0;
  for (size_t i = 0; i < n; ++i) {
    f.rho_m[i] = std::hypot(particles.x_m[i] - out.axis_x_m, particles.y_m[i] - out.axis_y_m);
    f.top_m[i] = particles.z_m[i] + particles.radius_m[i] - options.plate_z_m;
    rho_max = std::max(rho_max, f.rho_m[i]);
  }
  f.bins = static_cast<size_t>(std::floor(rho_max / f.bin_width_m)) + 1;
  // The whole-surface cone reads exposed grains whatever the envelope, so they are always found.
  f.exposed = exposed_grains(particles, f.top_m);
  return f;
}

size_t bin_of(const HeapFrame& f, size_t i) { return std::min(f.bins - 1, static_cast<size_t>(f.rho_m[i] / f.bin_width_m)); }

// One envelope per angular sector (seed 4.4.2, Fig. 4.26).
std::vector<Envelope> sector_envelopes(const HeapParticles& particles, const HeapFrame& f, const ReposeReadoutOptions& options,
                                       const ReposeReadout& out) {
  const bool highest = options.envelope == ReposeEnvelope::kHighest;
  const int sectors = options.sectors;
  std::vector<Envelope> env(static_cast<size_t>(sectors), Envelope(f.bins, highest));
  for (size_t i = 0; i < particles.size(); ++i) {
    double phi = std::atan2(particles.y_m[i] - out.axis_y_m, particles.x_m[i] - out.axis_x_m);  // (-pi, pi]
    int s = static_cast<int>(std::floor((phi + kPi) / (2.0 * kPi) * sectors));
    s = std::clamp(s, 0, sectors - 1);
    env[static_cast<size_t>(s)].add(bin_of(f, i), f.rho_m[i], f.top_m[i], highest || f.exposed[i]);
  }
  return env;
}

// Sector-averaged envelope with the min/max band over sectors (Fig. 4.27).
std::vector<Point> averaged_profile(const std::vector<Envelope>& sector_env, size_t bins, ReposeReadout& out) {
  std::vector<Point> profile;
  for (size_t k = 0; k < bins; ++k) {
    double sr = 0, sh = 0, lo = std::numeric_limits<double>::infinity(), hi = -lo;
    int count = 0;
    for (const auto& e : sector_env) {
      if (!e.has(k)) continue;
      sr += e.radius(k);
      sh += e.top(k);
      lo = std::min(lo, e.top(k));
      hi = std::max(hi, e.top(k));
      ++count;
    }
    if (count == 0) continue;
    // Weighted by the sectors behind each bin: near the axis a bin rests on one or two grains.
    profile.push_back({sr / count, sh / count, static_cast<double>(count)});
    out.profile_radius_m.push_back(sr / count);
    out.profile_height_m.push_back(sh / count);
    out.profile_min_m.push_back(lo);
    out.profile_max_m.push_back(hi);
    out.profile_sectors.push_back(count);
  }
  return profile;
}

// The heights every slope band is measured from, and which band rule applies.
struct HeapLevels {
  double base_m = 0, apex_raw_m = 0, span_m = 0, grain_m = 0, toe_m = 0;
  bool flat = false, tall = false;
};

HeapLevels heap_levels(const std::vector<std::vector<Point>>& sector_points, const std::vector<Point>& profile,
                       double mean_radius_m) {
  HeapLevels l;
  // Base level: what lies on the plate at the foot of every sector.
  std::vector<double> foot_tops;
  for (const auto& pts : sector_points)
    if (!pts.empty()) foot_tops.push_back(pts.back().height_m);
  l.base_m = median(foot_tops);
  l.apex_raw_m = l.base_m;
  for (const auto& p : profile) l.apex_raw_m = std::max(l.apex_raw_m, p.height_m);
  l.span_m = l.apex_raw_m - l.base_m;
  // Less than one grain of relief above the foot: there is no slope to select bands on.
  l.flat = l.span_m < 2.0 * mean_radius_m;
  // The toe: the lowest 1.5 grain diameters above the foot level b. A grain cannot stand under a
  // surface lower than itself and two cannot stack under one lower than two diameters, so there the
  // surface is stepped, not sloped: the envelope of synthetic cones 40 grain radii wide sags by 1-1.5
  // grain radii where the surface is 1.5-2.5 diameters above the plate (measured, mean of 40 heaps),
  // and with a floor of one diameter the bottom slope read 0.13-0.44 deg steep. Short heaps (a span
  // under 7.5 diameters, where 1.5 diameters would be more than a fifth of it; quick-fidelity DEM
  // heaps of 2 mm grains are 4-6 grains tall) keep a one-diameter toe and bands selected by height:
  // there both a taller toe and the radius re-selection of fit_band leave the bottom band a bin or
  // two wide and read worse (synthetic 35 deg cones 20 grain radii wide: mean bottom error +1.55 deg
  // against +0.75 deg; 7 of 15 DEM heaps invalid).
  l.grain_m = 2.0 * mean_radius_m;
  l.tall = l.span_m >= 7.5 * l.grain_m;
  l.toe_m = l.tall ? 1.5 * l.grain_m : l.grain_m;
  return l;
}

FittedLine slope_band(const std::vector<Point>& pts, const HeapLevels& l, double lo, double hi, double floor_m) {
  return l.tall ? fit_band(pts, l.base_m, l.span_m, lo, hi, floor_m)
                : fit_line(band(pts, l.base_m, l.span_m, lo, hi, l.flat, floor_m));
}

// Base radius per sector: foot-band points carried down to b along the bottom slope.
// Their floor is one grain diameter above b, lower than the slope bands' toe: on DEM heaps of
// quick fidelity (2 mm grains, 4-6 grains tall) a 1.5-diameter floor leaves most sectors without
// a foot point, and r would fall back to the outermost rolled grain (h/r 1-3 deg lower). Carrying
// a sagging toe point down the slope moves r by less than a grain: on synthetic cones h/r is
// unbiased either way (mean of 40 heaps within 0.05 deg at 25-45 deg).
std::vector<double> sector_base_radii(const std::vector<std::vector<Point>>& sector_points, const HeapLevels& l,
                                      double tan_bottom, const ReposeReadoutOptions& options) {
  const double foot_floor_m = l.grain_m;
  std::vector<double> sector_r;
  for (const auto& pts : sector_points) {
    if (pts.empty()) continue;
    double sum = 0;
    int used = 0;
    if (!l.flat && tan_bottom > 1e-3) {
      for (const auto& p : pts) {
        double f = (p.height_m - l.base_m) / l.span_m;
        if (f > options.bottom_band_low && f <= kFootBandHigh && p.height_m - l.base_m >= foot_floor_m) {
          sum += p.radius_m + (p.height_m - l.base_m) / tan_bottom;
          ++used;
        }
      }
    }
    // No slope or no point in the foot band: the sector's outermost grain is its edge.
    double r = used > 0 ? sum / used : pts.back().radius_m;
    sector_r.push_back(r);
  }
  return sector_r;
}

// h/r (Table 4.10): the heap height by a line near the axis, over the mean base radius.
void read_h_over_r(const std::vector<Point>& profile, const std::vector<std::vector<Point>>& sector_points,
                   const HeapLevels& l, const ReposeReadoutOptions& options, ReposeReadout& out) {
  const std::vector<double> sector_r = sector_base_radii(sector_points, l, -out.bottom_line.slope, options);
  double r_mean = 0;
  for (double r : sector_r) r_mean += r;
  r_mean = sector_r.empty() ? 0.0 : r_mean / static_cast<double>(sector_r.size());
  out.base_radius_m = r_mean;
  out.sector_base_radius_m = sector_r;

  // Heap height: line through the averaged envelope near the axis, read at the axis.
  std::vector<Point> central;
  for (const auto& p : profile)
    if (p.radius_m <= options.apex_radius_fraction * r_mean) central.push_back(p);
  out.apex_line = fit_line(central);
  out.heap_height_m = (out.apex_line.points >= 2 && !l.flat) ? out.apex_line.intercept_m : l.apex_raw_m;
  auto chord_deg = [&](double r) { return r > 0 ? std::atan2(out.heap_height_m - l.base_m, r) * kRadToDeg : 0.0; };
  out.h_over_r_deg = chord_deg(r_mean);
  for (double r : sector_r) out.sector_h_over_r_deg.push_back(chord_deg(r));
}

// Side view: a vertical cut through the axis, read on each side like the photographs (Table 3.9).
void read_side_cuts(const HeapParticles& particles, const HeapFrame& f, const HeapLevels& l,
                    const ReposeReadoutOptions& options, ReposeReadout& out) {
  const bool highest = options.envelope == ReposeEnvelope::kHighest;
  const double half =
      options.side_half_width_m > 0 ? options.side_half_width_m : kSideHalfWidthBaseRadii * out.base_radius_m;
  const double az = options.side_azimuth_deg * kPi / 180.0, ca = std::cos(az), sa = std::sin(az);
  Envelope left(f.bins, highest), right(f.bins, highest);
  for (size_t i = 0; i < particles.size(); ++i) {
    double dx = particles.x_m[i] - out.axis_x_m, dy = particles.y_m[i] - out.axis_y_m;
    double u = dx * ca + dy * sa, v = -dx * sa + dy * ca;
    if (std::abs(v) > half) continue;
    // Binned and placed by the grain's radial distance: a grain off the cut plane lies on the
    // slope at its radius, not at its projection (which would bend the profile near the axis).
    (u < 0 ? left : right).add(bin_of(f, i), f.rho_m[i], f.top_m[i], highest || f.exposed[i]);
  }
  auto lp = left.points(), rp = right.points();
  for (const auto& p : lp) {
    out.side_left_radius_m.push_back(p.radius_m);
    out.side_left_height_m.push_back(p.height_m);
  }
  for (const auto& p : rp) {
    out.side_right_radius_m.push_back(p.radius_m);
    out.side_right_height_m.push_back(p.height_m);
  }
  out.side_left_line = slope_band(lp, l, options.bottom_band_low, options.bottom_band_high, l.toe_m);
  out.side_right_line = slope_band(rp, l, options.bottom_band_low, options.bottom_band_high, l.toe_m);
  out.side_left_deg = out.side_left_line.angle_deg;
  out.side_right_deg = out.side_right_line.angle_deg;
}

// The whole-surface cone: one line through every exposed grain top (not a binned envelope) in
// the height band [cone_band_low, cone_band_high] of the span, i.e. a cone fitted to the heap's
// whole flank around the axis. It rests on hundreds of grains where the band operators rest on a
// few envelope bins and h/r on the apex and foot, so it reads the flank's slope with the least
// read-out noise (synthetic cones: tests/engine/readout_repose_angle_test.cpp). As in fit_band,
// the height band only locates the flank: after a first fit the grains are re-selected by radius
// between the radii where the line crosses the band's edges (selecting by a grain's own height
// truncates its roughness at the edges and tilts the line), twice, so the selection settles.
void read_surface_cone(const HeapFrame& f, const HeapLevels& l, const ReposeReadoutOptions& options, ReposeReadout& out) {
  std::vector<Point> surface;
  for (size_t i = 0; i < f.rho_m.size(); ++i)
    if (f.exposed[i]) surface.push_back({f.rho_m[i], f.top_m[i], 1.0});
  const double z_lo = l.base_m + std::max(options.cone_band_low * l.span_m, l.toe_m);
  const double z_hi = l.base_m + options.cone_band_high * l.span_m;
  FittedLine line = fit_line(band(surface, l.base_m, l.span_m, options.cone_band_low, options.cone_band_high, l.flat, l.toe_m));
  for (int pass = 0; pass < 2 && !l.flat && line.points >= 2 && line.slope < 0 && z_hi > z_lo; ++pass) {
    const double r_outer = (z_lo - line.intercept_m) / line.slope, r_inner = (z_hi - line.intercept_m) / line.slope;
    std::vector<Point> by_radius;
    for (const auto& p : surface)
      if (p.radius_m >= r_inner && p.radius_m <= r_outer) by_radius.push_back(p);
    FittedLine next = fit_line(by_radius);
    if (next.points < 2) break;
    line = next;
  }
  out.surface_cone_line = line;
  out.surface_cone_deg = line.angle_deg;
}

// Validity, most basic reason first; anything non-finite is replaced by 0 and named.
void judge(size_t n, const HeapLevels& l, const ReposeReadoutOptions& options, ReposeReadout& out) {
  if (static_cast<int>(n) < options.min_particles)
    out.reason = "too few particles: " + std::to_string(n) + " < min_particles " + std::to_string(options.min_particles);
  else if (l.flat)
    out.reason = "flat: the envelope rises less than one particle diameter above the base level";
  else if (out.bottom_line.points < 2 || out.top_line.points < 2)
    out.reason = "too few envelope bins in the bottom or top band for a regression";
  else if (out.side_left_line.points < 2 || out.side_right_line.points < 2)
    out.reason = "too few envelope bins on one side of the vertical cut";
  else if (out.surface_cone_line.points < 2)
    out.reason = "too few surface grains in the whole-surface cone's band";

  // The module promises no NaN: anything non-finite here is a bug made visible, not hidden.
  bool bad = false;
  for (double* v : {&out.h_over_r_deg, &out.bottom_deg, &out.top_deg, &out.side_left_deg, &out.side_right_deg,
                    &out.surface_cone_deg, &out.heap_height_m, &out.base_radius_m, &out.base_level_m})
    *v = finite_or_zero(*v, bad);
  for (auto* vec : {&out.sector_bottom_deg, &out.sector_top_deg, &out.sector_h_over_r_deg})
    for (double& v : *vec) v = finite_or_zero(v, bad);
  if (bad && out.reason.empty()) out.reason = "non-finite intermediate value (replaced by 0)";
  out.valid = out.reason.empty();
}

}  // namespace

ReposeReadout read_repose_angles(const HeapParticles& particles, const ReposeReadoutOptions& options) {
  check_particles(particles);
  check_options(options);
  ReposeReadout out;
  const size_t n = particles.size();
  out.particle_count = static_cast<int>(n);
  out.axis_x_m = options.axis_x_m;
  out.axis_y_m = options.axis_y_m;
  out.plate_z_m = options.plate_z_m;
  if (n == 0) {
    out.reason = "no particles";
    return out;
  }
  const HeapFrame frame = heap_frame(particles, options, out);
  const std::vector<Envelope> sector_env = sector_envelopes(particles, frame, options, out);
  std::vector<std::vector<Point>> sector_points;
  for (const auto& e : sector_env) sector_points.push_back(e.points());
  const std::vector<Point> profile = averaged_profile(sector_env, frame.bins, out);
  const HeapLevels levels = heap_levels(sector_points, profile, frame.mean_radius_m);
  out.base_level_m = levels.base_m;
  out.bands_by_radius = levels.tall;
  out.toe_m = levels.toe_m;

  out.bottom_line = slope_band(profile, levels, options.bottom_band_low, options.bottom_band_high, levels.toe_m);
  out.top_line = slope_band(profile, levels, options.top_band_low, options.top_band_high, 0.0);
  out.bottom_deg = out.bottom_line.angle_deg;
  out.top_deg = out.top_line.angle_deg;
  read_h_over_r(profile, sector_points, levels, options, out);
  for (const auto& pts : sector_points) {
    if (pts.empty()) continue;
    out.sector_bottom_deg.push_back(slope_band(pts, levels, options.bottom_band_low, options.bottom_band_high, levels.toe_m).angle_deg);
    out.sector_top_deg.push_back(slope_band(pts, levels, options.top_band_low, options.top_band_high, 0.0).angle_deg);
  }
  read_side_cuts(particles, frame, levels, options, out);
  read_surface_cone(frame, levels, options, out);
  judge(n, levels, options, out);
  return out;
}

namespace {
json line_json(const FittedLine& l) {
  return {{"slope", l.slope},
          {"intercept_m", l.intercept_m},
          {"radius_min_m", l.radius_min_m},
          {"radius_max_m", l.radius_max_m},
          {"points", l.points},
          {"angle_deg", l.angle_deg}};
}
}  // namespace

json to_json(const ReposeReadout& r) {
  json j;
  j["valid"] = r.valid;
  j["reason"] = r.reason;
  j["particle_count"] = r.particle_count;
  j["angles_deg"] = {{"h_over_r", r.h_over_r_deg},
                     {"bottom", r.bottom_deg},
                     {"top", r.top_deg},
                     {"side_left", r.side_left_deg},
                     {"side_right", r.side_right_deg},
                     {"surface_cone", r.surface_cone_deg}};
  j["heap_height_m"] = r.heap_height_m;
  j["base_radius_m"] = r.base_radius_m;
  j["base_level_m"] = r.base_level_m;
  j["bands_by_radius"] = r.bands_by_radius;
  j["toe_m"] = r.toe_m;
  j["axis_m"] = {r.axis_x_m, r.axis_y_m};
  j["plate_z_m"] = r.plate_z_m;
  j["bin_width_m"] = r.bin_width_m;
  j["sector_angles_deg"] = {{"bottom", r.sector_bottom_deg}, {"top", r.sector_top_deg}, {"h_over_r", r.sector_h_over_r_deg}};
  j["sector_base_radius_m"] = r.sector_base_radius_m;
  j["profile"] = {{"radius_m", r.profile_radius_m},
                  {"height_m", r.profile_height_m},
                  {"min_height_m", r.profile_min_m},
                  {"max_height_m", r.profile_max_m},
                  {"sectors", r.profile_sectors}};
  j["side_profile"] = {{"left", {{"radius_m", r.side_left_radius_m}, {"height_m", r.side_left_height_m}}},
                       {"right", {{"radius_m", r.side_right_radius_m}, {"height_m", r.side_right_height_m}}}};
  j["fits"] = {{"bottom", line_json(r.bottom_line)},
               {"top", line_json(r.top_line)},
               {"apex", line_json(r.apex_line)},
               {"side_left", line_json(r.side_left_line)},
               {"side_right", line_json(r.side_right_line)},
               {"surface_cone", line_json(r.surface_cone_line)}};
  return j;
}

}  // namespace regocal
