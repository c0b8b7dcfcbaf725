#pragma once
// The inner face of a finite cylinder (a tube standing on a plate), including its two rim edges, so
// a particle under the bottom rim of a lifting tube is pushed by the rim rather than cut by it.
#include <cmath>
#include <string>

#include "engine/core/vec3.hpp"

namespace regocal {

struct CylinderWall {
  std::string name;
  int material = 0;
  Vec3 base_center_m;    // centre of the bottom rim
  Vec3 axis{0, 0, 1};    // unit
  double radius_m = 0;   // inner radius
  double height_m = 0;
  Vec3 velocity_m_s;     // translation (a lifting tube)
};

// Nearest point of the finite inner surface to the sphere centre; returns false when the sphere
// is outside the tube between its rims (the wall is one-sided: it holds particles in).
// `reach_m`: gaps beyond it are of no interest, and the common case (well inside the tube) returns
// false without a square root.
inline bool cylinder_gap(const CylinderWall& w, const Vec3& center, double radius, double& gap_m, Vec3& normal,
                         double reach_m = 0.0) {
  const Vec3 d = center - w.base_center_m;
  const double s = dot(d, w.axis);
  const Vec3 radial = d - s * w.axis;
  const double rho2 = norm2(radial);
  const double inner = w.radius_m - radius - reach_m;
  if (s >= 0 && s <= w.height_m && inner > 0 && rho2 < inner * inner) return false;
  const double rho = std::sqrt(rho2);
  if (rho <= 0) return false;
  const Vec3 e_r = radial * (1.0 / rho);
  if (s >= 0 && s <= w.height_m) {
    if (rho > w.radius_m) return false;
    gap_m = (w.radius_m - rho) - radius;
    normal = -e_r;
    return true;
  }
  // Beyond a rim: the nearest surface point is on the rim circle.
  const double s_rim = s < 0 ? 0.0 : w.height_m;
  const Vec3 rim_point = w.base_center_m + s_rim * w.axis + w.radius_m * e_r;
  const Vec3 v = center - rim_point;
  const double dist = norm(v);
  if (dist <= 0 || dist > radius + radius) return false;
  gap_m = dist - radius;
  normal = v * (1.0 / dist);
  return true;
}

}  // namespace regocal
