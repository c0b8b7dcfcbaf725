#include "engine/particles/insertion.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <unordered_map>

#include "engine/config/config_reader.hpp"

namespace regocal {

double InsertionRegion::volume_m3() const {
  if (kind == Kind::Box) {
    Vec3 d = box_max_m - box_min_m;
    return d.x * d.y * d.z;
  }
  return M_PI * radius_m * radius_m * (z_max_m - z_min_m);
}

InsertionRegion InsertionRegion::box(const Vec3& lo, const Vec3& hi) {
  InsertionRegion r;
  r.kind = Kind::Box;
  r.box_min_m = lo;
  r.box_max_m = hi;
  return r;
}

InsertionRegion InsertionRegion::cylinder(double cx, double cy, double radius, double z_min, double z_max) {
  InsertionRegion r;
  r.kind = Kind::Cylinder;
  r.center_x_m = cx;
  r.center_y_m = cy;
  r.radius_m = radius;
  r.z_min_m = z_min;
  r.z_max_m = z_max;
  return r;
}

namespace {
struct Grid {
  double cell;
  std::unordered_map<std::int64_t, std::vector<std::uint32_t>> cells;
  static std::int64_t key(std::int64_t x, std::int64_t y, std::int64_t z) {
    return (x & 0x1FFFFF) | ((y & 0x1FFFFF) << 21) | ((z & 0x1FFFFF) << 42);
  }
  std::int64_t coord(double v) const { return static_cast<std::int64_t>(std::floor(v / cell)); }
  void add(const Vec3& p, std::uint32_t i) { cells[key(coord(p.x), coord(p.y), coord(p.z))].push_back(i); }
};
}  // namespace

void insert_particles(Particles& p, const InsertionRegion& region, std::size_t count, const SizeDistribution& sizes,
                      int material_index, double density_kg_m3, std::uint64_t seed, const std::string& count_field) {
  std::mt19937_64 rng(seed);
  std::vector<double> radii(count);
  for (auto& r : radii) r = sizes.sample_radius_m(rng);
  std::sort(radii.begin(), radii.end(), std::greater<double>());
  double r_max = sizes.max_radius_m();
  for (double r : p.radius_m) r_max = std::max(r_max, r);
  Grid grid{2.0 * r_max, {}};
  for (std::size_t i = 0; i < p.size(); ++i) grid.add(p.position_m[i], static_cast<std::uint32_t>(i));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int max_attempts = 20000;
  double placed_volume = 0;
  for (std::size_t k = 0; k < count; ++k) {
    const double r = radii[k];
    bool placed = false;
    for (int attempt = 0; attempt < max_attempts && !placed; ++attempt) {
      Vec3 c;
      if (region.kind == InsertionRegion::Kind::Box) {
        Vec3 lo = region.box_min_m + Vec3{r, r, r}, hi = region.box_max_m - Vec3{r, r, r};
        if (hi.x < lo.x || hi.y < lo.y || hi.z < lo.z) break;
        c = {lo.x + (hi.x - lo.x) * u(rng), lo.y + (hi.y - lo.y) * u(rng), lo.z + (hi.z - lo.z) * u(rng)};
      } else {
        double rr = region.radius_m - r;
        if (rr <= 0 || region.z_max_m - region.z_min_m < 2 * r) break;
        double rad = rr * std::sqrt(u(rng)), phi = 2 * M_PI * u(rng);
        c = {region.center_x_m + rad * std::cos(phi), region.center_y_m + rad * std::sin(phi),
             region.z_min_m + r + (region.z_max_m - region.z_min_m - 2 * r) * u(rng)};
      }
      bool overlap = false;
      std::int64_t cx = grid.coord(c.x), cy = grid.coord(c.y), cz = grid.coord(c.z);
      for (std::int64_t dx = -1; dx <= 1 && !overlap; ++dx)
        for (std::int64_t dy = -1; dy <= 1 && !overlap; ++dy)
          for (std::int64_t dz = -1; dz <= 1 && !overlap; ++dz) {
            auto it = grid.cells.find(Grid::key(cx + dx, cy + dy, cz + dz));
            if (it == grid.cells.end()) continue;
            for (std::uint32_t j : it->second) {
              double s = r + p.radius_m[j];
              if (norm2(p.position_m[j] - c) < s * s) {
                overlap = true;
                break;
              }
            }
          }
      if (!overlap) {
        p.add(c, r, material_index, density_kg_m3);
        grid.add(c, static_cast<std::uint32_t>(p.size() - 1));
        placed_volume += (4.0 / 3.0) * M_PI * r * r * r;
        placed = true;
      }
    }
    if (!placed) {
      throw ConfigError(count_field, "could not insert particle " + std::to_string(k + 1) + " of " +
                                         std::to_string(count) + " without overlap: the insertion region is full at a packing fraction of " +
                                         std::to_string(placed_volume / region.volume_m3()) +
                                         " (random insertion jams near 0.3); use fewer or smaller particles or a larger region");
    }
  }
}

}  // namespace regocal
