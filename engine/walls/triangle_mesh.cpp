#include "engine/walls/triangle_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>

namespace regocal {

namespace {

std::string mesh_label(const TriangleMesh& m) {
  return "mesh '" + (m.name.empty() ? std::string("(unnamed)") : m.name) + "'";
}

Vec3 vmin(const Vec3& a, const Vec3& b) {
  return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
Vec3 vmax(const Vec3& a, const Vec3& b) {
  return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}

Aabb triangle_box(const TriangleMesh& m, int t) {
  const auto& tri = m.triangles[t];
  const Vec3& a = m.vertices[tri[0]];
  const Vec3& b = m.vertices[tri[1]];
  const Vec3& c = m.vertices[tri[2]];
  return {vmin(a, vmin(b, c)), vmax(a, vmax(b, c))};
}

double box_distance2(const Aabb& box, const Vec3& p) {
  double d2 = 0;
  for (int i = 0; i < 3; ++i) {
    double lo = box.min[i], hi = box.max[i], v = p[i];
    double d = v < lo ? lo - v : (v > hi ? v - hi : 0.0);
    d2 += d * d;
  }
  return d2;
}

}  // namespace

// ------------------------------------------------------------------------------- topology
void TriangleMesh::build_topology() {
  const int nv = vertex_count();
  const int nt = triangle_count();
  for (int t = 0; t < nt; ++t) {
    const auto& tri = triangles[t];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] < 0 || tri[k] >= nv) {
        throw std::runtime_error(mesh_label(*this) + ": triangle " + std::to_string(t) +
                                 " references vertex " + std::to_string(tri[k]) +
                                 ", allowed range [0, " + std::to_string(nv - 1) + "]");
      }
    }
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
      throw std::runtime_error(mesh_label(*this) + ": triangle " + std::to_string(t) +
                               " repeats a vertex (degenerate)");
    }
    const Vec3 &a = vertices[tri[0]], &b = vertices[tri[1]], &c = vertices[tri[2]];
    double longest2 = std::max({norm2(b - a), norm2(c - b), norm2(a - c)});
    // Collinear within rounding: the normal would be noise, the contact query meaningless.
    if (norm(cross(b - a, c - a)) <= 1e-12 * longest2) {
      throw std::runtime_error(mesh_label(*this) + ": triangle " + std::to_string(t) +
                               " has zero area (collinear vertices)");
    }
  }

  // Unique edges by sorting (min vertex, max vertex, triangle, local edge): deterministic ids.
  std::vector<std::tuple<int, int, int, int>> half;
  half.reserve(3 * triangles.size());
  for (int t = 0; t < nt; ++t) {
    for (int k = 0; k < 3; ++k) {
      int u = triangles[t][k], w = triangles[t][(k + 1) % 3];
      half.emplace_back(std::min(u, w), std::max(u, w), t, k);
    }
  }
  std::sort(half.begin(), half.end());
  edges.clear();
  edge_triangles.clear();
  triangle_edges.assign(nt, {-1, -1, -1});
  for (size_t i = 0; i < half.size();) {
    size_t j = i;
    while (j < half.size() && std::get<0>(half[j]) == std::get<0>(half[i]) &&
           std::get<1>(half[j]) == std::get<1>(half[i])) {
      ++j;
    }
    if (j - i > 2) {
      throw std::runtime_error(mesh_label(*this) + ": edge between vertices " +
                               std::to_string(std::get<0>(half[i])) + " and " +
                               std::to_string(std::get<1>(half[i])) + " is shared by " +
                               std::to_string(j - i) + " triangles (non-manifold; at most 2 allowed)");
    }
    int e = static_cast<int>(edges.size());
    edges.push_back({std::get<0>(half[i]), std::get<1>(half[i])});
    std::array<int, 2> et{std::get<2>(half[i]), -1};
    if (j - i == 2) et[1] = std::get<2>(half[i + 1]);
    if (et[0] == et[1]) {
      throw std::runtime_error(mesh_label(*this) + ": triangle " + std::to_string(et[0]) +
                               " uses one edge twice");
    }
    edge_triangles.push_back(et);
    for (size_t h = i; h < j; ++h) triangle_edges[std::get<2>(half[h])][std::get<3>(half[h])] = e;
    i = j;
  }

  auto build_csr = [nv](std::vector<int>& start, std::vector<int>& list, auto&& for_each_pair) {
    start.assign(nv + 1, 0);
    for_each_pair([&](int v, int) { ++start[v + 1]; });
    for (int v = 0; v < nv; ++v) start[v + 1] += start[v];
    list.assign(start[nv], -1);
    std::vector<int> fill(start.begin(), start.end() - 1);
    for_each_pair([&](int v, int item) { list[fill[v]++] = item; });
  };
  build_csr(vertex_triangle_start, vertex_triangle_list, [&](auto&& f) {
    for (int t = 0; t < nt; ++t)
      for (int k = 0; k < 3; ++k) f(triangles[t][k], t);
  });
  build_csr(vertex_edge_start, vertex_edge_list, [&](auto&& f) {
    for (int e = 0; e < edge_count(); ++e) {
      f(edges[e][0], e);
      f(edges[e][1], e);
    }
  });

  update_geometry();
  reference_normals = normals;
}

void TriangleMesh::update_geometry() {
  const int nt = triangle_count();
  normals.assign(nt, Vec3{});
  areas_m2.assign(nt, 0.0);
  vertex_normals.assign(vertex_count(), Vec3{});
  for (int t = 0; t < nt; ++t) {
    const auto& tri = triangles[t];
    Vec3 c2 = cross(vertices[tri[1]] - vertices[tri[0]], vertices[tri[2]] - vertices[tri[0]]);
    double len = norm(c2);
    areas_m2[t] = 0.5 * len;
    normals[t] = len > 0 ? c2 / len : Vec3{};
    // |c2| = 2 area, so summing c2 is the area-weighted normal sum.
    for (int k = 0; k < 3; ++k) vertex_normals[tri[k]] += c2;
  }
  for (auto& n : vertex_normals) {
    double len = norm(n);
    n = len > 0 ? n / len : Vec3{};
  }
  ++shape_version;
}

void TriangleMesh::translate(const Vec3& d) {
  for (auto& v : vertices) v += d;
  offset_m += d;
}

Aabb TriangleMesh::bounding_box() const {
  if (vertices.empty()) return {};
  Aabb b{vertices[0], vertices[0]};
  for (const auto& v : vertices) {
    b.min = vmin(b.min, v);
    b.max = vmax(b.max, v);
  }
  return b;
}

std::span<const int> TriangleMesh::triangles_of_vertex(int v) const {
  return {vertex_triangle_list.data() + vertex_triangle_start[v],
          static_cast<size_t>(vertex_triangle_start[v + 1] - vertex_triangle_start[v])};
}

std::span<const int> TriangleMesh::edges_of_vertex(int v) const {
  return {vertex_edge_list.data() + vertex_edge_start[v],
          static_cast<size_t>(vertex_edge_start[v + 1] - vertex_edge_start[v])};
}

double TriangleMesh::total_area_m2() const {
  double s = 0;
  for (double a : areas_m2) s += a;
  return s;
}

double TriangleMesh::enclosed_volume_m3() const {
  double s = 0;
  for (const auto& tri : triangles) {
    s += dot(vertices[tri[0]], cross(vertices[tri[1]], vertices[tri[2]]));
  }
  return s / 6.0;
}

bool mesh_is_closed_and_consistent(const TriangleMesh& mesh, std::string* why) {
  auto fail = [&](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  if (mesh.edge_triangles.size() != mesh.edges.size() ||
      mesh.triangle_edges.size() != mesh.triangles.size()) {
    return fail("topology not built");
  }
  for (int e = 0; e < mesh.edge_count(); ++e) {
    const auto& et = mesh.edge_triangles[e];
    if (et[1] < 0) return fail("edge " + std::to_string(e) + " has only one triangle (open mesh)");
    // Consistent orientation: the two triangles traverse the edge in opposite directions.
    int dir[2];
    for (int s = 0; s < 2; ++s) {
      const auto& tri = mesh.triangles[et[s]];
      int k = 0;
      while (mesh.triangle_edges[et[s]][k] != e) ++k;
      dir[s] = tri[k] == mesh.edges[e][0] ? 1 : -1;
    }
    if (dir[0] == dir[1]) {
      return fail("triangles " + std::to_string(et[0]) + " and " + std::to_string(et[1]) +
                  " traverse edge " + std::to_string(e) + " in the same direction");
    }
  }
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    if (!(mesh.areas_m2[t] > 0)) return fail("triangle " + std::to_string(t) + " has zero area");
    if (t < static_cast<int>(mesh.reference_normals.size()) &&
        dot(mesh.normals[t], mesh.reference_normals[t]) <= 0) {
      return fail("triangle " + std::to_string(t) + " is inverted against its reference normal");
    }
  }
  return true;
}

// ------------------------------------------------------------------------------- closest point
TrianglePoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Ericson (2005) sec. 5.1.5, ClosestPtPointTriangle: test the vertex regions, then the edge
  // regions, else the projection lies inside the face.
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return {a, MeshFeature::Vertex, 0, {1, 0, 0}};
  const Vec3 bp = p - b;
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return {b, MeshFeature::Vertex, 1, {0, 1, 0}};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {a + v * ab, MeshFeature::Edge, 0, {1 - v, v, 0}};
  }
  const Vec3 cp = p - c;
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return {c, MeshFeature::Vertex, 2, {0, 0, 1}};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {a + w * ac, MeshFeature::Edge, 2, {1 - w, 0, w}};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {b + w * (c - b), MeshFeature::Edge, 1, {0, 1 - w, w}};
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return {a + ab * v + ac * w, MeshFeature::Face, 0, {1 - v - w, v, w}};
}

// ------------------------------------------------------------------------------- contacts
namespace {

struct RawContact {
  int triangle;
  MeshFeature kind;
  int local;
  Vec3 point;
  double distance;
};

// Re-classify by barycentric coordinates with a tolerance, so that a point on a shared edge or
// vertex gets the same feature from every triangle that holds it.
void snap_feature(RawContact& rc, const std::array<double, 3>& bary) {
  constexpr double kEps = 1e-9;
  int zeros = 0, zero_index = -1, nonzero_index = -1;
  for (int i = 0; i < 3; ++i) {
    if (bary[i] < kEps) {
      ++zeros;
      zero_index = i;
    } else {
      nonzero_index = i;
    }
  }
  if (zeros == 0) {
    rc.kind = MeshFeature::Face;
    rc.local = 0;
  } else if (zeros == 1) {
    rc.kind = MeshFeature::Edge;
    rc.local = (zero_index + 1) % 3;  // the edge not containing the zero-weight vertex
  } else {
    rc.kind = MeshFeature::Vertex;
    rc.local = nonzero_index < 0 ? 0 : nonzero_index;
  }
}

template <class T>
bool contains(const std::vector<T>& v, const T& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

// Unit vector in triangle t's plane, perpendicular to edge e, pointing into t.
Vec3 inward_edge_normal(const TriangleMesh& m, int t, int e) {
  const Vec3& p0 = m.vertices[m.edges[e][0]];
  const Vec3& p1 = m.vertices[m.edges[e][1]];
  const auto& tri = m.triangles[t];
  int opposite = tri[0];
  for (int k = 0; k < 3; ++k) {
    if (tri[k] != m.edges[e][0] && tri[k] != m.edges[e][1]) opposite = tri[k];
  }
  Vec3 u = p1 - p0;
  u = u / norm(u);
  Vec3 w = m.vertices[opposite] - p0;
  w -= dot(w, u) * u;
  return w / norm(w);
}

}  // namespace

void sphere_mesh_contacts(const TriangleMesh& mesh, std::span<const int> candidate_triangles,
                          const Vec3& center, double radius_m, double extra_range_m,
                          std::vector<MeshContact>& out, bool one_sided) {
  out.clear();
  const double range = radius_m + extra_range_m;
  // Per-thread scratch reused across calls: no heap traffic in the contact loop.
  struct Scratch {
    std::vector<RawContact> raw;
    std::vector<int> face_tris, kept_edges, kept_vertices;
  };
  thread_local Scratch scratch;
  std::vector<RawContact>& raw = scratch.raw;
  raw.clear();
  for (int t : candidate_triangles) {
    const auto& tri = mesh.triangles[t];
    const Vec3& a = mesh.vertices[tri[0]];
    if (one_sided && dot(center - a, mesh.normals[t]) < 0) continue;
    TrianglePoint cp = closest_point_on_triangle(center, a, mesh.vertices[tri[1]],
                                                 mesh.vertices[tri[2]]);
    double d = norm(center - cp.point);
    if (!(d < range)) continue;
    RawContact rc{t, cp.kind, cp.local, cp.point, d};
    snap_feature(rc, cp.barycentric);
    raw.push_back(rc);
  }
  if (raw.empty()) return;

  auto emit = [&](const RawContact& rc, int feature) {
    MeshContact c;
    c.feature_id = feature;
    c.triangle = rc.triangle;
    c.kind = rc.kind;
    c.point = rc.point;
    const Vec3 n = mesh.normals[rc.triangle];
    if (rc.kind == MeshFeature::Face) {
      // Exactly the plane's answer: signed distance along the face normal.
      double s = dot(center - rc.point, n);
      c.normal = s >= 0 ? n : -n;
      c.distance_m = std::abs(s);
    } else {
      c.distance_m = rc.distance;
      c.normal = rc.distance > 0 ? (center - rc.point) / rc.distance : n;
    }
    out.push_back(c);
  };

  std::vector<int>& face_tris = scratch.face_tris;
  face_tris.clear();
  for (const auto& rc : raw) {
    if (rc.kind == MeshFeature::Face) {
      face_tris.push_back(rc.triangle);
      emit(rc, mesh.face_feature(rc.triangle));
    }
  }
  constexpr double kShadowTol = 1e-9;  // relative: exact ties (centre above the edge) are kept
  std::vector<int>& kept_edges = scratch.kept_edges;
  kept_edges.clear();
  for (const auto& rc : raw) {
    if (rc.kind != MeshFeature::Edge) continue;
    const int e = mesh.triangle_edges[rc.triangle][rc.local];
    if (contains(kept_edges, e)) continue;
    const auto& et = mesh.edge_triangles[e];
    if (contains(face_tris, et[0]) || (et[1] >= 0 && contains(face_tris, et[1]))) continue;
    const Vec3 dir = center - rc.point;
    bool shadowed = false;
    for (int s = 0; s < 2 && !shadowed; ++s) {
      if (et[s] < 0) continue;
      if (dot(dir, inward_edge_normal(mesh, et[s], e)) > kShadowTol * rc.distance) shadowed = true;
    }
    if (shadowed) continue;
    kept_edges.push_back(e);
    emit(rc, mesh.edge_feature(e));
  }
  std::vector<int>& kept_vertices = scratch.kept_vertices;
  kept_vertices.clear();
  for (const auto& rc : raw) {
    if (rc.kind != MeshFeature::Vertex) continue;
    const int v = mesh.triangles[rc.triangle][rc.local];
    if (contains(kept_vertices, v)) continue;
    bool drop = false;
    for (int t : mesh.triangles_of_vertex(v)) {
      if (contains(face_tris, t)) drop = true;
    }
    const Vec3 dir = center - mesh.vertices[v];
    for (int e : mesh.edges_of_vertex(v)) {
      if (drop) break;
      if (contains(kept_edges, e)) drop = true;
      int w = mesh.edges[e][0] == v ? mesh.edges[e][1] : mesh.edges[e][0];
      Vec3 along = mesh.vertices[w] - mesh.vertices[v];
      if (dot(dir, along) > kShadowTol * rc.distance * norm(along)) drop = true;
    }
    if (drop) continue;
    kept_vertices.push_back(v);
    emit(rc, mesh.vertex_feature(v));
  }
}

void brute_force_candidates(const TriangleMesh& mesh, const Vec3& center, double reach_m,
                            std::vector<int>& out) {
  out.clear();
  const double r2 = reach_m * reach_m;
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    if (box_distance2(triangle_box(mesh, t), center) <= r2) out.push_back(t);
  }
}

// ------------------------------------------------------------------------------- search grid
MeshSearchGrid::MeshSearchGrid(const TriangleMesh& mesh, double cell_size_m) {
  build(mesh, cell_size_m);
}

void MeshSearchGrid::build(const TriangleMesh& mesh, double cell_size_m) {
  const int nt = mesh.triangle_count();
  triangle_count_ = nt;
  built_version_ = mesh.shape_version;
  built_offset_ = mesh.offset_m;
  boxes_.resize(nt);
  Aabb all = mesh.bounding_box();
  double extent_sum = 0;
  for (int t = 0; t < nt; ++t) {
    boxes_[t] = triangle_box(mesh, t);
    const Vec3 s = boxes_[t].max - boxes_[t].min;
    extent_sum += std::max({s.x, s.y, s.z});
  }
  const Vec3 span = all.max - all.min;
  const double largest = std::max({span.x, span.y, span.z, 1e-300});
  double cell = cell_size_m > 0 ? cell_size_m : (nt > 0 ? 1.5 * extent_sum / nt : largest);
  if (!(cell > 0)) cell = largest;
  // Cap the cell count (memory) at about 2^21: a coarser grid only costs more candidates.
  constexpr double kMaxCells = 2097152.0;
  auto cells_for = [&](double h) {
    double n = 1;
    for (int i = 0; i < 3; ++i) n *= std::max(1.0, std::ceil(span[i] / h));
    return n;
  };
  while (cells_for(cell) > kMaxCells) cell *= 1.25;
  cell_ = cell;
  origin_ = all.min;
  for (int i = 0; i < 3; ++i) dims_[i] = std::max(1, static_cast<int>(std::ceil(span[i] / cell)));

  auto cell_range = [&](const Aabb& b, std::array<int, 3>& lo, std::array<int, 3>& hi) {
    for (int i = 0; i < 3; ++i) {
      lo[i] = std::clamp(static_cast<int>(std::floor((b.min[i] - origin_[i]) / cell_)), 0, dims_[i] - 1);
      hi[i] = std::clamp(static_cast<int>(std::floor((b.max[i] - origin_[i]) / cell_)), 0, dims_[i] - 1);
    }
  };
  const size_t ncell = static_cast<size_t>(dims_[0]) * dims_[1] * dims_[2];
  cell_start_.assign(ncell + 1, 0);
  auto for_cells = [&](int t, auto&& f) {
    std::array<int, 3> lo, hi;
    cell_range(boxes_[t], lo, hi);
    for (int k = lo[2]; k <= hi[2]; ++k)
      for (int j = lo[1]; j <= hi[1]; ++j)
        for (int i = lo[0]; i <= hi[0]; ++i)
          f((static_cast<size_t>(k) * dims_[1] + j) * dims_[0] + i);
  };
  for (int t = 0; t < nt; ++t) for_cells(t, [&](size_t c) { ++cell_start_[c + 1]; });
  for (size_t c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_items_.assign(cell_start_[ncell], -1);
  std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (int t = 0; t < nt; ++t) for_cells(t, [&](size_t c) { cell_items_[fill[c]++] = t; });
}

bool MeshSearchGrid::is_current(const TriangleMesh& mesh) const {
  return built_version_ == mesh.shape_version && triangle_count_ == mesh.triangle_count();
}

void MeshSearchGrid::sync(const TriangleMesh& mesh) {
  if (!is_current(mesh)) build(mesh, cell_);
}

void MeshSearchGrid::candidates(const TriangleMesh& mesh, const Vec3& center, double reach_m,
                                std::vector<int>& out) const {
  out.clear();
  if (!is_current(mesh)) {
    throw std::logic_error(mesh_label(mesh) +
                           ": search grid is stale (vertices moved); call sync() first");
  }
  if (triangle_count_ == 0) return;
  // Query in the frame the grid was built in; a rigid translation is just an offset.
  const Vec3 p = center - (mesh.offset_m - built_offset_);
  // Inflate slightly so rounding in the offset never drops a candidate (superset guarantee).
  const double reach = reach_m * (1 + 1e-12) + 1e-12 * cell_;
  std::array<int, 3> lo, hi;
  for (int i = 0; i < 3; ++i) {
    double a = std::floor((p[i] - reach - origin_[i]) / cell_);
    double b = std::floor((p[i] + reach - origin_[i]) / cell_);
    if (b < 0 || a > dims_[i] - 1) return;  // query box outside the grid
    lo[i] = static_cast<int>(std::max(0.0, a));
    hi[i] = static_cast<int>(std::min<double>(dims_[i] - 1, b));
  }
  const double r2 = reach * reach;
  for (int k = lo[2]; k <= hi[2]; ++k)
    for (int j = lo[1]; j <= hi[1]; ++j)
      for (int i = lo[0]; i <= hi[0]; ++i) {
        const size_t c = (static_cast<size_t>(k) * dims_[1] + j) * dims_[0] + i;
        for (int q = cell_start_[c]; q < cell_start_[c + 1]; ++q) {
          const int t = cell_items_[q];
          if (box_distance2(boxes_[t], p) <= r2) out.push_back(t);
        }
      }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
}

}  // namespace regocal
