#include "engine/readout/synthetic_heap.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>

#include "engine/config/config_reader.hpp"

namespace regocal {

namespace {

constexpr double kPi = 3.14159265358979323846;

// splitmix64 (Steele, Lea & Flood 2014): tiny, fast, and the same sequence on every platform,
// unlike std::uniform_real_distribution whose algorithm is left to the library.
struct SplitMix64 {
  std::uint64_t state;
  double uniform() {  // [0, 1)
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }
};

double profile_height(const std::vector<double>& r, const std::vector<double>& h, double rho) {
  if (rho > r.back()) return 0.0;
  for (size_t i = 1; i < r.size(); ++i) {
    if (rho <= r[i]) {
      double t = (rho - r[i - 1]) / (r[i] - r[i - 1]);
      return h[i - 1] + t * (h[i] - h[i - 1]);
    }
  }
  return h.back();
}

void require(bool ok, const std::string& field, const std::string& message) {
  if (!ok) throw ConfigError(field, message);
}

// Column positions over the disc |p| <= extent, no two closer than min_distance: Bridson's (2007)
// Poisson-disc sampling, a random close packing of discs without the rows a lattice would show
// to a vertical cut. Starts at the axis so every heap has a column under its apex.
std::vector<std::array<double, 2>> poisson_disc_columns(double extent, double min_distance, SplitMix64& rng) {
  const double cell = min_distance / std::sqrt(2.0);
  const int n = static_cast<int>(std::ceil(2.0 * extent / cell)) + 1;
  std::vector<int> grid(static_cast<size_t>(n) * n, -1);
  std::vector<std::array<double, 2>> pts;
  auto cell_of = [&](double v) { return std::clamp(static_cast<int>((v + extent) / cell), 0, n - 1); };
  auto try_add = [&](double x, double y) {
    if (x * x + y * y > extent * extent) return false;
    int ci = cell_of(x), cj = cell_of(y);
    for (int i = std::max(0, ci - 2); i <= std::min(n - 1, ci + 2); ++i)
      for (int j = std::max(0, cj - 2); j <= std::min(n - 1, cj + 2); ++j) {
        int q = grid[static_cast<size_t>(i) * n + j];
        if (q >= 0 && std::hypot(pts[q][0] - x, pts[q][1] - y) < min_distance) return false;
      }
    grid[static_cast<size_t>(ci) * n + cj] = static_cast<int>(pts.size());
    pts.push_back({x, y});
    return true;
  };
  try_add(0.0, 0.0);
  std::vector<int> active{0};
  constexpr int kAttempts = 30;  // Bridson's k
  while (!active.empty()) {
    size_t pick = std::min(active.size() - 1, static_cast<size_t>(rng.uniform() * active.size()));
    auto base = pts[active[pick]];
    bool added = false;
    for (int t = 0; t < kAttempts && !added; ++t) {
      double ang = 2.0 * kPi * rng.uniform();
      double dist = min_distance * (1.0 + rng.uniform());  // annulus [d, 2d]
      added = try_add(base[0] + dist * std::cos(ang), base[1] + dist * std::sin(ang));
      if (added) active.push_back(static_cast<int>(pts.size()) - 1);
    }
    if (!added) {
      active[pick] = active.back();
      active.pop_back();
    }
  }
  return pts;
}

}  // namespace

HeapParticles make_synthetic_heap(const std::vector<double>& profile_radius_m,
                                  const std::vector<double>& profile_height_m, double particle_radius_m,
                                  unsigned seed, const SyntheticHeapOptions& options) {
  const auto& pr = profile_radius_m;
  const auto& ph = profile_height_m;
  require(pr.size() >= 2 && pr.size() == ph.size(), "profile_radius_m",
          "needs at least 2 points and as many heights as radii (got " + std::to_string(pr.size()) + " radii, " +
              std::to_string(ph.size()) + " heights)");
  require(pr[0] == 0.0, "profile_radius_m", "must start at the axis (0 m)");
  for (size_t i = 0; i < pr.size(); ++i) {
    require(std::isfinite(pr[i]) && (i == 0 || pr[i] > pr[i - 1]), "profile_radius_m",
            "must be finite and strictly increasing");
    require(std::isfinite(ph[i]) && ph[i] >= 0.0, "profile_height_m", "must be finite and >= 0 m");
  }
  require(std::isfinite(particle_radius_m) && particle_radius_m > 0.0 && particle_radius_m <= 0.25 * pr.back(),
          "particle_radius_m", "must be in (0, profile radius / 4] m");
  require(std::isfinite(options.roughness_fraction) && options.roughness_fraction >= 0.0 &&
              options.roughness_fraction <= 1.0,
          "roughness_fraction", "must be in [0, 1]");
  require(std::isfinite(options.base_layer_radius_m) && options.base_layer_radius_m >= 0.0 &&
              options.base_layer_radius_m <= 1e3 * pr.back(),
          "base_layer_radius_m", "must be in [0, 1000 * profile radius] m");
  require(std::isfinite(options.axis_x_m) && std::isfinite(options.axis_y_m) && std::isfinite(options.plate_z_m),
          "axis_x_m", "axis and plate position must be finite");

  const double a = particle_radius_m;
  const double extent = std::max(pr.back(), options.base_layer_radius_m);
  SplitMix64 rng{0x5DEECE66Dull ^ (static_cast<std::uint64_t>(seed) * 0x2545F4914F6CDD1Dull)};
  const auto columns = poisson_disc_columns(extent, 2.0 * a, rng);

  HeapParticles heap;
  for (const auto& c : columns) {
    double lowering = options.roughness_fraction * a * rng.uniform();
    double rho = std::hypot(c[0], c[1]);
    double surface = profile_height(pr, ph, rho) - lowering;  // where this column's top grain ends
    std::vector<double> z;                                      // centres above the plate
    if (surface >= 2.0 * a) {
      // As many grains as fit without overlap; the lowest rests on the plate, the top one touches
      // the (lowered) surface, the others are spaced evenly between them.
      int m = static_cast<int>(std::floor((surface - 2.0 * a) / (2.0 * a))) + 1;
      double top_centre = surface - a;
      for (int k = 0; k < m; ++k) z.push_back(m == 1 ? a : a + (top_centre - a) * k / (m - 1));
    } else if (rho <= options.base_layer_radius_m) {
      z.push_back(a);
    }
    for (double zc : z) {
      heap.x_m.push_back(options.axis_x_m + c[0]);
      heap.y_m.push_back(options.axis_y_m + c[1]);
      heap.z_m.push_back(options.plate_z_m + zc);
      heap.radius_m.push_back(a);
    }
  }
  return heap;
}

HeapParticles make_synthetic_cone(double angle_deg, double base_radius_m, double particle_radius_m, unsigned seed,
                                  const SyntheticHeapOptions& options) {
  require(std::isfinite(angle_deg) && angle_deg > 0.0 && angle_deg < 80.0, "angle_deg", "must be in (0, 80) deg");
  require(std::isfinite(base_radius_m) && base_radius_m > 0.0, "base_radius_m", "must be > 0 m");
  double height = std::tan(angle_deg * kPi / 180.0) * base_radius_m;
  return make_synthetic_heap({0.0, base_radius_m}, {height, 0.0}, particle_radius_m, seed, options);
}

HeapParticles make_synthetic_flat_layer(double layer_radius_m, double particle_radius_m, int layers, unsigned seed,
                                        const SyntheticHeapOptions& options) {
  require(layers >= 1 && layers <= 1000, "layers", "must be in [1, 1000]");
  require(std::isfinite(layer_radius_m) && layer_radius_m > 0.0, "layer_radius_m", "must be > 0 m");
  // Profile one radius above `layers` stacked grains: the roughness lowering (<= one radius) then
  // never removes a grain, it only spaces the top grain of a column by up to a radius.
  double height = (2.0 * layers + 1.0) * particle_radius_m + 1e-9 * particle_radius_m;
  return make_synthetic_heap({0.0, layer_radius_m}, {height, height}, particle_radius_m, seed, options);
}

}  // namespace regocal
