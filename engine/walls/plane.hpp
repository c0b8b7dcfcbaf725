#pragma once
// An infinite plane wall (or a finite circular plate when extent_radius_m is set), one-sided: it
// pushes particles towards +normal. It can translate (velocity_m_s moves its point) and its surface
// can slide in its own plane without moving (surface_velocity_m_s: a turning disc under a pin).
#include <limits>
#include <string>

#include "engine/core/vec3.hpp"

namespace regocal {

struct PlaneWall {
  std::string name;
  int material = 0;
  Vec3 point_m;
  Vec3 normal{0, 0, 1};  // unit, pointing into the domain
  Vec3 velocity_m_s;
  Vec3 surface_velocity_m_s;
  double extent_radius_m = std::numeric_limits<double>::infinity();
  bool measure_force = false;
};

// Signed gap between a sphere and the plane (negative = overlap) and the contact normal.
// Returns false when the sphere is behind the plane's centre or outside a finite plate.
inline bool plane_gap(const PlaneWall& w, const Vec3& center, double radius, double& gap_m) {
  const Vec3 d = center - w.point_m;
  const double h = dot(d, w.normal);
  if (h < 0) return false;  // behind the wall: not ours to push
  if (w.extent_radius_m < std::numeric_limits<double>::infinity()) {
    const Vec3 in_plane = d - h * w.normal;
    if (norm2(in_plane) > w.extent_radius_m * w.extent_radius_m) return false;
  }
  gap_m = h - radius;
  return true;
}

}  // namespace regocal
