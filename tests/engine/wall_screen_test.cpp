// The wall screen (engine/system/wall_screen.hpp) is conservative: a sphere it leaves out of a
// plane's or a cylinder's step cannot touch that wall while it and the wall move by less than the
// margin together, so skipping it changes no result.
#include <catch2/catch.hpp>
#include <random>

#include "engine/system/wall_screen.hpp"

using namespace regocal;

namespace {
Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  const Vec3 v{n(rng), n(rng), n(rng)};
  return v * (1.0 / norm(v));
}

struct Count {
  int left_out = 0, kept = 0, touched_after_left_out = 0, touching_left_out = 0;
};

// For random spheres near `wall`, screened with margin M: after moves of the sphere and the wall by
// at most 0.75 M together, a left-out sphere must still be out of reach (gap >= range or no gap).
template <class Wall, class Gap, class Move>
Count probe(const Wall& wall, Gap&& gap_of, Move&& moved, const Vec3& around, double spread, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double M = 1e-3;  // twice a 0.5 mm skin
  Count c;
  for (int k = 0; k < 20000; ++k) {
    const double r = 3e-4 + 7e-4 * u(rng), range = u(rng) < 0.5 ? 0.0 : 2e-6 * u(rng);
    const Vec3 x = around + (spread * u(rng)) * random_unit(rng);
    double gap0;
    Vec3 n0;
    const bool touching = gap_of(wall, x, r, range, gap0, n0) && gap0 < range;
    if (may_reach(wall, x, r, range, M)) {
      ++c.kept;
      continue;
    }
    ++c.left_out;
    c.touching_left_out += touching;
    for (int m = 0; m < 8; ++m) {
      const double share = u(rng);
      const Vec3 dx = (0.75 * M * share * u(rng)) * random_unit(rng), dw = (0.75 * M * (1 - share) * u(rng)) * random_unit(rng);
      const Wall w2 = moved(wall, dw);
      double gap;
      Vec3 n;
      c.touched_after_left_out += gap_of(w2, x + dx, r, range, gap, n) && gap < range;
    }
  }
  return c;
}
}  // namespace

TEST_CASE("the wall screen leaves out only spheres that cannot reach a plane or a cylinder before the next screen", "[walls][screen]") {
  auto plane_gap_of = [](const PlaneWall& w, const Vec3& x, double r, double, double& gap, Vec3& n) {
    n = w.normal;
    return plane_gap(w, x, r, gap);
  };
  auto move_plane = [](PlaneWall w, const Vec3& d) {
    w.point_m += d;
    return w;
  };
  auto cylinder_gap_of = [](const CylinderWall& w, const Vec3& x, double r, double range, double& gap, Vec3& n) {
    return cylinder_gap(w, x, r, gap, n, range);
  };
  auto move_cylinder = [](CylinderWall w, const Vec3& d) {
    w.base_center_m += d;
    return w;
  };
  SECTION("an infinite plane, tilted") {
    PlaneWall w;
    w.point_m = {0.01, -0.02, 0.003};
    w.normal = Vec3{0.3, -0.2, 1.0} * (1.0 / norm(Vec3{0.3, -0.2, 1.0}));
    const Count c = probe(w, plane_gap_of, move_plane, w.point_m, 0.006, 1);
    CHECK(c.touched_after_left_out == 0);
    CHECK(c.touching_left_out == 0);
    CHECK(c.left_out > 5000);  // it does leave spheres out (in front, and behind)
    CHECK(c.kept > 2000);
  }
  SECTION("a finite plate (the pin-on-disc's and the lift's plates)") {
    PlaneWall w;
    w.extent_radius_m = 0.004;
    const Count c = probe(w, plane_gap_of, move_plane, {0.004, 0, 0}, 0.006, 2);
    CHECK(c.touched_after_left_out == 0);
    CHECK(c.touching_left_out == 0);
    CHECK(c.left_out > 5000);
    CHECK(c.kept > 2000);
  }
  SECTION("a cylinder: inside, near the inner face, by the rims and outside") {
    CylinderWall w;
    w.base_center_m = {0.001, 0.002, 0.0};
    w.radius_m = 0.01;
    w.height_m = 0.02;
    for (const Vec3 around : {Vec3{0.001, 0.002, 0.01}, Vec3{0.011, 0.002, 0.0}, Vec3{0.001, 0.012, 0.02}}) {
      const Count c = probe(w, cylinder_gap_of, move_cylinder, around, 0.008, 3);
      CHECK(c.touched_after_left_out == 0);
      CHECK(c.touching_left_out == 0);
      CHECK(c.left_out + c.kept == 20000);
    }
    // Spheres well inside are left out; one against the face is kept.
    CHECK_FALSE(may_reach(w, {0.001, 0.002, 0.01}, 5e-4, 0.0, 1e-3));
    CHECK(may_reach(w, {0.0105, 0.002, 0.01}, 5e-4, 0.0, 1e-3));
  }
}
