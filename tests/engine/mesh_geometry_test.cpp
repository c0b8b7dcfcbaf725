// Closest point on a triangle (all 7 Voronoi regions) and mesh topology of the builders.
#include <catch2/catch.hpp>

#include <random>

#include "engine/config/config_reader.hpp"
#include "engine/walls/mesh_builders.hpp"
#include "engine/walls/triangle_mesh.hpp"

using namespace regocal;

namespace {
void require_near(const Vec3& got, const Vec3& want, double tol = 1e-14) {
  INFO("got (" << got.x << ", " << got.y << ", " << got.z << ") want (" << want.x << ", " << want.y
               << ", " << want.z << ")");
  REQUIRE(norm(got - want) <= tol);
}
}  // namespace

TEST_CASE("closest point on triangle in all 7 Voronoi regions", "[mesh]") {
  const Vec3 a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};
  struct Case {
    Vec3 p, want;
    MeshFeature kind;
    int local;
  };
  // Hand-computed: the triangle is the unit right triangle in z = 0.
  const Case cases[] = {
      {{-1, -1, 0.5}, {0, 0, 0}, MeshFeature::Vertex, 0},
      {{2, -0.5, 1}, {1, 0, 0}, MeshFeature::Vertex, 1},
      {{-0.5, 2, -1}, {0, 1, 0}, MeshFeature::Vertex, 2},
      {{0.3, -1, 2}, {0.3, 0, 0}, MeshFeature::Edge, 0},     // edge a-b
      {{1, 1, 0.5}, {0.5, 0.5, 0}, MeshFeature::Edge, 1},    // edge b-c
      {{-2, 0.4, 0}, {0, 0.4, 0}, MeshFeature::Edge, 2},     // edge c-a
      {{0.2, 0.3, -0.7}, {0.2, 0.3, 0}, MeshFeature::Face, 0},
  };
  for (const auto& cs : cases) {
    TrianglePoint r = closest_point_on_triangle(cs.p, a, b, c);
    require_near(r.point, cs.want);
    REQUIRE(r.kind == cs.kind);
    REQUIRE(r.local == cs.local);
    // Barycentric weights reproduce the point.
    require_near(r.barycentric[0] * a + r.barycentric[1] * b + r.barycentric[2] * c, cs.want);
  }
  TrianglePoint f = closest_point_on_triangle({0.2, 0.3, -0.7}, a, b, c);
  REQUIRE(f.barycentric[0] == Approx(0.5).margin(1e-15));
}

TEST_CASE("closest point on a tilted triangle is never beaten by sampled points", "[mesh]") {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 a{u(rng), u(rng), u(rng)}, b{u(rng), u(rng), u(rng)}, c{u(rng), u(rng), u(rng)};
    const Vec3 p{2 * u(rng), 2 * u(rng), 2 * u(rng)};
    TrianglePoint r = closest_point_on_triangle(p, a, b, c);
    const double d = norm(p - r.point);
    double best = INFINITY;
    const int n = 60;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const Vec3 q = a + (double(i) / n) * (b - a) + (double(j) / n) * (c - a);
        best = std::min(best, norm(p - q));
      }
    REQUIRE(d <= best + 1e-12);
    // Sampling resolution bounds how far above the true minimum the best sample can be.
    const double h = std::max({norm(b - a), norm(c - a), norm(c - b)}) / n;
    REQUIRE(best - d <= h);
  }
}

TEST_CASE("plate and box topology", "[mesh]") {
  TriangleMesh plate = make_plate({0, 0, 0}, 1.0, 2.0, 2, 3, true);
  REQUIRE(plate.triangle_count() == 12);
  REQUIRE(plate.vertex_count() == 12);
  // Euler for a disc: V - E + F = 1.
  REQUIRE(plate.vertex_count() - plate.edge_count() + plate.triangle_count() == 1);
  for (const auto& n : plate.normals) require_near(n, {0, 0, 1});
  REQUIRE(plate.total_area_m2() == Approx(2.0).epsilon(1e-14));
  TriangleMesh down = make_plate({0, 0, 0}, 1.0, 2.0, 2, 3, false);
  for (const auto& n : down.normals) require_near(n, {0, 0, -1});
  // Interior vertex (1,1) of the 2x2-cell plate has 6 triangles.
  TriangleMesh p2 = make_plate({0, 0, 0}, 1.0, 1.0, 2, 2, true);
  REQUIRE(p2.triangles_of_vertex(4).size() == 6);
  REQUIRE(p2.feature_count() == 8 + 16 + 9);

  for (bool inward : {false, true}) {
    TriangleMesh box = make_box({0, 0, 0}, {1, 2, 3}, 3, inward);
    REQUIRE(box.vertex_count() == 6 * 9 + 2);
    REQUIRE(box.triangle_count() == 12 * 9);
    REQUIRE(box.edge_count() == 3 * box.triangle_count() / 2);
    std::string why;
    REQUIRE(mesh_is_closed_and_consistent(box, &why));
    REQUIRE(box.enclosed_volume_m3() == Approx(inward ? -6.0 : 6.0).epsilon(1e-13));
    REQUIRE(box.total_area_m2() == Approx(2 * (2 + 3 + 6)).epsilon(1e-13));
  }
  REQUIRE_FALSE(mesh_is_closed_and_consistent(plate));
}

TEST_CASE("bad meshes and builder arguments are rejected with a named cause", "[mesh]") {
  REQUIRE_THROWS_AS(make_plate({0, 0, 0}, -1.0, 1.0, 1, 1), ConfigError);
  REQUIRE_THROWS_WITH(make_box({0, 0, 0}, {1, 1, 1}, 0, false), Catch::Contains("n_per_edge"));
  TriangleMesh m;
  m.name = "broken";
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  m.triangles = {{0, 1, 7}};
  REQUIRE_THROWS_WITH(m.build_topology(), Catch::Contains("broken") && Catch::Contains("vertex 7"));
  m.triangles = {{0, 1, 2}, {0, 1, 3}, {1, 0, 4}};  // edge 0-1 shared three times
  REQUIRE_THROWS_WITH(m.build_topology(), Catch::Contains("non-manifold"));
  m.triangles = {{0, 1, 1}};
  REQUIRE_THROWS_WITH(m.build_topology(), Catch::Contains("degenerate"));
}

TEST_CASE("translate moves vertices and the offset, not the normals", "[mesh]") {
  TriangleMesh box = make_box({0, 0, 0}, {1, 1, 1}, 2, false);
  const auto normals = box.normals;
  const long version = box.shape_version;
  box.translate({0.5, -1, 2});
  Aabb bb = box.bounding_box();
  require_near(bb.min, {0.5, -1, 2});
  require_near(bb.max, {1.5, 0, 3});
  require_near(box.offset_m, {0.5, -1, 2});
  REQUIRE(box.shape_version == version);
  for (size_t t = 0; t < normals.size(); ++t) require_near(box.normals[t], normals[t]);
}
