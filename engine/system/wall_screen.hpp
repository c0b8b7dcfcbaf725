#pragma once
// The screen that lets the plane and cylinder steps of pass 2 skip the particles far from a wall
// (wall_forces.cpp, System::screen_walls_if_needed). It must be conservative: where it says a
// particle cannot reach a wall, the wall step would have found no contact at every step until the
// next screen, so skipping the particle changes no bit (tests/engine/wall_screen_test.cpp).
#include <cmath>
#include <limits>

#include "engine/walls/cylinder.hpp"
#include "engine/walls/plane.hpp"

namespace regocal {

// Whether a sphere at `center` can come within `range_m` of touching the wall while the sphere and
// the wall together move at most `margin_m` (a conservative screen: where it says no, may_touch
// says no at every step until the next screen). Planes: not far in front, not behind, not beside
// a finite plate. Cylinders: not well inside the tube radially (then neither its inner face nor
// a rim is within reach, whatever the axial position).
inline bool may_reach(const PlaneWall& w, const Vec3& center, double radius, double range_m, double margin_m) {
  const Vec3 d = center - w.point_m;
  const double h = dot(d, w.normal);
  if (h < -margin_m || h - radius >= range_m + margin_m) return false;
  if (w.extent_radius_m < std::numeric_limits<double>::infinity()) {
    const double beside = w.extent_radius_m + margin_m;
    if (norm2(d - h * w.normal) > beside * beside) return false;
  }
  return true;
}
inline bool may_reach(const CylinderWall& w, const Vec3& center, double radius, double range_m, double margin_m) {
  const Vec3 d = center - w.base_center_m;
  const Vec3 radial = d - dot(d, w.axis) * w.axis;
  const double clear = w.radius_m - radius - range_m - margin_m;
  return !(clear > 0 && norm2(radial) < clear * clear);
}

// The wall's position, and whether it kept its shape, since it was screened.
inline double moved_m(const PlaneWall& now, const PlaneWall& then) { return norm(now.point_m - then.point_m); }
inline double moved_m(const CylinderWall& now, const CylinderWall& then) { return norm(now.base_center_m - then.base_center_m); }
inline bool same_shape(const PlaneWall& a, const PlaneWall& b) {
  return a.normal.x == b.normal.x && a.normal.y == b.normal.y && a.normal.z == b.normal.z && a.extent_radius_m == b.extent_radius_m;
}
inline bool same_shape(const CylinderWall& a, const CylinderWall& b) {
  return a.axis.x == b.axis.x && a.axis.y == b.axis.y && a.axis.z == b.axis.z && a.radius_m == b.radius_m && a.height_m == b.height_m;
}

}  // namespace regocal
