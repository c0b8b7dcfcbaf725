#pragma once
// Seeded insertion of N spheres without overlap (random sequential addition, largest first, with a
// cell grid for the overlap test). Random addition jams near a packing fraction of ~0.3, so dense
// fills insert into a taller region and let gravity settle them (see experiments/repose.cpp).
#include <cstdint>

#include "engine/particles/particles.hpp"
#include "engine/particles/size_distribution.hpp"

namespace regocal {

struct InsertionRegion {
  enum class Kind { Box, Cylinder } kind = Kind::Box;
  Vec3 box_min_m, box_max_m;                       // Box
  double center_x_m = 0, center_y_m = 0, radius_m = 0;  // Cylinder (vertical axis)
  double z_min_m = 0, z_max_m = 0;                 // Cylinder height range
  double volume_m3() const;
  static InsertionRegion box(const Vec3& lo, const Vec3& hi);
  static InsertionRegion cylinder(double cx, double cy, double radius, double z_min, double z_max);
};

// Appends `count` particles to `p`; also avoids the particles already in `p`. Throws ConfigError on
// `count_field` when they do not fit (the message gives the packing fraction reached).
void insert_particles(Particles& p, const InsertionRegion& region, std::size_t count, const SizeDistribution& sizes,
                      int material_index, double density_kg_m3, std::uint64_t seed, const std::string& count_field);

}  // namespace regocal
