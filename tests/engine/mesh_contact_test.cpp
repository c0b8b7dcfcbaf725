// Sphere-mesh contacts: one contact per smooth surface patch, one per face of a concave corner,
// and the search grid finds the same contacts as brute force.
#include <catch2/catch.hpp>

#include <random>

#include "engine/walls/mesh_builders.hpp"
#include "engine/walls/triangle_mesh.hpp"

using namespace regocal;

namespace {
std::vector<int> all_triangles(const TriangleMesh& m) {
  std::vector<int> t(m.triangle_count());
  for (int i = 0; i < m.triangle_count(); ++i) t[i] = i;
  return t;
}
std::vector<MeshContact> contacts(const TriangleMesh& m, const Vec3& c, double r, bool one_sided = false) {
  std::vector<MeshContact> out;
  sphere_mesh_contacts(m, all_triangles(m), c, r, 0.0, out, one_sided);
  return out;
}
}  // namespace

TEST_CASE("sphere on the shared edge of two coplanar triangles: one plane-like contact", "[mesh]") {
  // 2x2 cells on a 1 m plate: cell (0,0) has its diagonal from (-0.5,-0.5) to (0,0).
  TriangleMesh plate = make_plate({0, 0, 0.1}, 1.0, 1.0, 2, 2, true);
  const double r = 0.01, h = 0.009;
  const Vec3 centres[] = {
      {-0.25, -0.25, 0.1 + h},          // on the cell diagonal
      {0.0, -0.3, 0.1 + h},             // on the edge between two cells
      {-0.25 + 1e-13, -0.25, 0.1 + h},  // a rounding error off the diagonal
      {1e-14, -0.3 - 1e-14, 0.1 + h},
  };
  const double offsets[] = {0, 0, 1e-13, 1.5e-14};  // in-plane distance from the exact feature
  for (int i = 0; i < 4; ++i) {
    const Vec3& c = centres[i];
    auto out = contacts(plate, c, r);
    REQUIRE(out.size() == 1);
    // An infinite plane z = 0.1 would give normal +z and distance h; a centre a rounding error
    // off the edge may tilt the normal by at most that offset / h.
    REQUIRE(norm(out[0].normal - Vec3{0, 0, 1}) < 1e-12 + offsets[i] / h);
    REQUIRE(out[0].distance_m == Approx(h).epsilon(1e-12));
    REQUIRE(std::abs(out[0].point.z - 0.1) < 1e-15);
  }
  auto on_edge = contacts(plate, centres[1], r);
  REQUIRE(on_edge[0].kind == MeshFeature::Edge);
  REQUIRE(on_edge[0].feature_id >= plate.triangle_count());
  REQUIRE(on_edge[0].feature_id < plate.triangle_count() + plate.edge_count());
}

TEST_CASE("sphere on a vertex shared by 6 triangles: one contact", "[mesh]") {
  TriangleMesh plate = make_plate({0, 0, 0}, 1.0, 1.0, 2, 2, true);
  const int v = 4;  // the centre vertex (0,0,0)
  REQUIRE(plate.triangles_of_vertex(v).size() == 6);
  REQUIRE(norm(plate.vertices[v]) == 0.0);
  for (const Vec3& c : {Vec3{0, 0, 0.008}, Vec3{1e-14, -1e-14, 0.008}}) {
    auto out = contacts(plate, c, 0.01);
    REQUIRE(out.size() == 1);
    REQUIRE(norm(out[0].normal - Vec3{0, 0, 1}) < 1e-12 + norm(Vec3{c.x, c.y, 0}) / 0.008);
    REQUIRE(out[0].distance_m == Approx(0.008).epsilon(1e-12));
  }
  auto out = contacts(plate, {0, 0, 0.008}, 0.01);
  REQUIRE(out[0].kind == MeshFeature::Vertex);
  REQUIRE(out[0].feature_id == plate.vertex_feature(v));
}

TEST_CASE("large sphere over a fine coplanar fan: exactly one contact anywhere", "[mesh]") {
  // Triangles 50 mm, sphere radius 200 mm: many non-adjacent edges lie within range, only the
  // local-minimum rule keeps them from counting twice.
  TriangleMesh plate = make_plate({0, 0, 0}, 1.0, 1.0, 20, 20, true);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> xy(-0.2, 0.2), hz(0.02, 0.19);
  for (int trial = 0; trial < 300; ++trial) {
    const Vec3 c{xy(rng), xy(rng), hz(rng)};
    auto out = contacts(plate, c, 0.2);
    INFO("centre " << c.x << ", " << c.y << ", " << c.z);
    REQUIRE(out.size() == 1);
    REQUIRE(out[0].distance_m == Approx(c.z).epsilon(1e-12));
    REQUIRE(norm(out[0].normal - Vec3{0, 0, 1}) < 1e-12);
  }
}

TEST_CASE("sphere in a concave box corner touches each wall once", "[mesh]") {
  TriangleMesh box = make_box({0, 0, 0}, {1, 1, 1}, 2, true);  // particles inside
  // Two walls: x = 0 and y = 0 (z = 0.5 lies on a grid line: edge contacts inside each face).
  auto two = contacts(box, {0.1, 0.12, 0.5}, 0.15);
  REQUIRE(two.size() == 2);
  std::vector<double> dist;
  for (const auto& c : two) {
    const bool nx = norm(c.normal - Vec3{1, 0, 0}) < 1e-12, ny = norm(c.normal - Vec3{0, 1, 0}) < 1e-12;
    REQUIRE((nx || ny));
    REQUIRE(c.distance_m == Approx(nx ? 0.1 : 0.12).epsilon(1e-12));
  }
  REQUIRE(norm(two[0].normal - two[1].normal) > 1.0);
  // Three walls in the corner.
  auto three = contacts(box, {0.1, 0.1, 0.1}, 0.15);
  REQUIRE(three.size() == 3);
  for (const auto& c : three) REQUIRE(c.distance_m == Approx(0.1).epsilon(1e-12));
}

TEST_CASE("convex box edge gives one edge contact; one-sided ignores the far side", "[mesh]") {
  TriangleMesh box = make_box({0, 0, 0}, {1, 1, 1}, 2, false);  // outward normals
  auto out = contacts(box, {1.05, 0.3, 1.05}, 0.1);
  REQUIRE(out.size() == 1);
  REQUIRE(out[0].kind == MeshFeature::Edge);
  REQUIRE(out[0].distance_m == Approx(std::sqrt(2.0) * 0.05).epsilon(1e-12));
  REQUIRE(norm(out[0].normal - Vec3{1, 0, 1} / std::sqrt(2.0)) < 1e-12);
  // A sphere inside an outward-normal box is behind every face: two-sided sees the walls,
  // one-sided sees none.
  REQUIRE(contacts(box, {0.05, 0.5, 0.3}, 0.1, false).size() == 1);
  REQUIRE(contacts(box, {0.05, 0.5, 0.3}, 0.1, true).empty());
  // Outside the x = 0 face it is in front: one-sided keeps it.
  auto front = contacts(box, {-0.05, 0.5, 0.3}, 0.1, true);
  REQUIRE(front.size() == 1);
  REQUIRE(norm(front[0].normal - Vec3{-1, 0, 0}) < 1e-12);
  // extra_range_m reports a gap contact just outside the radius, and nothing beyond.
  std::vector<MeshContact> gap;
  sphere_mesh_contacts(box, all_triangles(box), {-0.105, 0.5, 0.3}, 0.1, 0.01, gap, true);
  REQUIRE(gap.size() == 1);
  sphere_mesh_contacts(box, all_triangles(box), {-0.115, 0.5, 0.3}, 0.1, 0.01, gap, true);
  REQUIRE(gap.empty());
}

TEST_CASE("search grid: superset of brute force and identical contacts", "[mesh]") {
  TriangleMesh box = make_box({-0.02, -0.01, 0}, {0.02, 0.01, 0.03}, 8, true);
  MeshSearchGrid grid(box);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> ux(-0.03, 0.03), uy(-0.02, 0.02), uz(-0.01, 0.04),
      ur(0.0005, 0.004);
  std::vector<int> brute, fast;
  std::vector<MeshContact> cb, cf;
  int with_contacts = 0;
  auto check = [&](const Vec3& c, double r) {
    const double skin = 0.0005;
    brute_force_candidates(box, c, r + skin, brute);
    grid.candidates(box, c, r + skin, fast);
    for (int t : brute) REQUIRE(std::binary_search(fast.begin(), fast.end(), t));
    REQUIRE(fast.size() <= brute.size() + 2);
    sphere_mesh_contacts(box, brute, c, r, 0.0, cb);
    sphere_mesh_contacts(box, fast, c, r, 0.0, cf);
    REQUIRE(cb.size() == cf.size());
    for (size_t i = 0; i < cb.size(); ++i) {
      REQUIRE(cb[i].feature_id == cf[i].feature_id);
      REQUIRE(cb[i].distance_m == cf[i].distance_m);
    }
    if (!cb.empty()) ++with_contacts;
  };
  for (int i = 0; i < 500; ++i) check({ux(rng), uy(rng), uz(rng)}, ur(rng));
  REQUIRE(with_contacts > 50);
  REQUIRE(fast.size() < static_cast<size_t>(box.triangle_count()));

  // Rigid translation: no rebuild needed, still the same answers.
  box.translate({0.003, -0.002, 0.001});
  REQUIRE(grid.is_current(box));
  for (int i = 0; i < 200; ++i) check({ux(rng), uy(rng), uz(rng)}, ur(rng));
  // Vertex motion makes the grid stale until sync().
  box.vertices[0].x -= 1e-4;
  box.update_geometry();
  REQUIRE_THROWS_AS(grid.candidates(box, {0, 0, 0}, 0.01, fast), std::logic_error);
  grid.sync(box);
  for (int i = 0; i < 100; ++i) check({ux(rng), uy(rng), uz(rng)}, ur(rng));
}

TEST_CASE("random spheres inside and outside a finely meshed box match the analytic box", "[mesh]") {
  // Inside a container (inward normals) a sphere feels every wall plane closer than its radius,
  // once each; outside a solid box (outward normals) it feels the box once if it is within range.
  TriangleMesh inside = make_box({0, 0, 0}, {1, 1, 1}, 6, true);
  TriangleMesh outside = make_box({0, 0, 0}, {1, 1, 1}, 6, false);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u01(0.0, 1.0), uout(-0.3, 1.3), ur(0.05, 0.3);
  int multi = 0, edge_or_vertex = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const double r = ur(rng);
    const Vec3 c{u01(rng), u01(rng), u01(rng)};
    std::vector<double> planes;
    for (int i = 0; i < 3; ++i) {
      if (c[i] < r) planes.push_back(c[i]);
      if (1 - c[i] < r) planes.push_back(1 - c[i]);
    }
    for (bool one_sided : {false, true}) {
      auto out = contacts(inside, c, r, one_sided);
      INFO("inside centre " << c.x << " " << c.y << " " << c.z << " r " << r);
      REQUIRE(out.size() == planes.size());
      std::vector<double> got;
      for (const auto& k : out) got.push_back(k.distance_m);
      std::sort(got.begin(), got.end());
      std::sort(planes.begin(), planes.end());
      for (size_t i = 0; i < got.size(); ++i) REQUIRE(got[i] == Approx(planes[i]).epsilon(1e-12));
    }
    if (planes.size() > 1) ++multi;

    const Vec3 q{uout(rng), uout(rng), uout(rng)};
    Vec3 gap;  // from the box to q, zero inside
    for (int i = 0; i < 3; ++i) {
      const double d = q[i] < 0 ? q[i] : (q[i] > 1 ? q[i] - 1 : 0.0);
      (i == 0 ? gap.x : i == 1 ? gap.y : gap.z) = d;
    }
    if (norm(gap) == 0) continue;
    auto out = contacts(outside, q, r, true);
    INFO("outside centre " << q.x << " " << q.y << " " << q.z << " r " << r);
    REQUIRE(out.size() == (norm(gap) < r ? 1u : 0u));
    if (!out.empty()) {
      REQUIRE(out[0].distance_m == Approx(norm(gap)).epsilon(1e-12));
      REQUIRE(norm(out[0].normal - gap / norm(gap)) < 1e-9);
      if (out[0].kind != MeshFeature::Face) ++edge_or_vertex;
    }
  }
  REQUIRE(multi > 100);
  REQUIRE(edge_or_vertex > 50);
}
