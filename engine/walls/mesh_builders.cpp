#include "engine/walls/mesh_builders.hpp"

#include <cmath>
#include <map>
#include <sstream>

#include "engine/config/config_reader.hpp"

namespace regocal {

namespace {
void require_positive(const std::string& field, double v) {
  if (!(v > 0) || !std::isfinite(v)) {
    std::ostringstream s;
    s << "must be a finite length > 0 m, got " << v;
    throw ConfigError(field, s.str());
  }
}
void require_cells(const std::string& field, int n) {
  if (n < 1 || n > 100000) {
    throw ConfigError(field, "must be an integer in [1, 100000], got " + std::to_string(n));
  }
}
// Two triangles for the quad v00 v10 v11 v01 (in that order around it), wound counter-clockwise
// about the quad's normal when `ccw`, clockwise otherwise (the normal is (v10 - v00) x (v01 - v00)).
void push_quad(TriangleMesh& m, int v00, int v10, int v11, int v01, bool ccw) {
  if (ccw) {
    m.triangles.push_back({v00, v10, v11});
    m.triangles.push_back({v00, v11, v01});
  } else {
    m.triangles.push_back({v00, v11, v10});
    m.triangles.push_back({v00, v01, v11});
  }
}
}  // namespace

TriangleMesh make_plate(const Vec3& center, double lx_m, double ly_m, int nx, int ny,
                        bool normal_up, const std::string& name) {
  require_positive("lx_m", lx_m);
  require_positive("ly_m", ly_m);
  require_cells("nx", nx);
  require_cells("ny", ny);
  TriangleMesh m;
  m.name = name;
  const double x0 = center.x - 0.5 * lx_m, y0 = center.y - 0.5 * ly_m;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i)
      m.vertices.push_back({x0 + lx_m * i / nx, y0 + ly_m * j / ny, center.z});
  auto id = [nx](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      // counter-clockwise seen from +z when the normal is up
      push_quad(m, id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1), normal_up);
    }
  m.build_topology();
  return m;
}

TriangleMesh make_box(const Vec3& min_m, const Vec3& max_m, int n, bool inward_normals,
                      const std::string& name) {
  require_positive("max_m.x - min_m.x", max_m.x - min_m.x);
  require_positive("max_m.y - min_m.y", max_m.y - min_m.y);
  require_positive("max_m.z - min_m.z", max_m.z - min_m.z);
  require_cells("n_per_edge", n);
  TriangleMesh m;
  m.name = name;
  // Vertices live on the integer lattice {0..n}^3 restricted to the surface; a map shares them.
  std::map<std::array<int, 3>, int> index;
  auto vertex = [&](const std::array<int, 3>& g) {
    auto it = index.find(g);
    if (it != index.end()) return it->second;
    const int id = static_cast<int>(m.vertices.size());
    m.vertices.push_back({min_m.x + (max_m.x - min_m.x) * g[0] / n,
                          min_m.y + (max_m.y - min_m.y) * g[1] / n,
                          min_m.z + (max_m.z - min_m.z) * g[2] / n});
    index.emplace(g, id);
    return id;
  };
  // Face with fixed axis `a` at lattice value s (0 or n); (u, v) the other two axes in cyclic
  // order so that u x v = +e_a; outward is +e_a at s = n and -e_a at s = 0.
  for (int a = 0; a < 3; ++a) {
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    for (int side = 0; side < 2; ++side) {
      const int s = side == 0 ? 0 : n;
      const bool ccw = (side == 1) != inward_normals;  // counter-clockwise about +e_a
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          auto g = [&](int di, int dj) {
            std::array<int, 3> p{};
            p[a] = s;
            p[u] = i + di;
            p[v] = j + dj;
            return vertex(p);
          };
          const int v00 = g(0, 0), v10 = g(1, 0), v11 = g(1, 1), v01 = g(0, 1);
          push_quad(m, v00, v10, v11, v01, ccw);
        }
    }
  }
  m.build_topology();
  return m;
}

}  // namespace regocal
