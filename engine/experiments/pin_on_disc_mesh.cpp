#include "engine/experiments/pin_on_disc_mesh.hpp"

#include <cmath>

#include "engine/config/config_reader.hpp"

namespace regocal {

namespace {
void require_length(const char* field, double v) {
  if (!(v > 0) || !std::isfinite(v)) throw ConfigError(field, "must be a finite length > 0 m");
}
void require_cells(const char* field, int n) {
  if (n < 1 || n > 100000) throw ConfigError(field, "must be an integer in [1, 100000], got " + std::to_string(n));
}
}  // namespace

TriangleMesh make_pin_mesh(double length_m, double width_m, double front_height_m, double lead_run_m,
                           double bottom_z_m, int nx, int ny, int nz, const std::string& name) {
  require_length("length_m", length_m);
  require_length("width_m", width_m);
  require_length("front_height_m", front_height_m);
  if (!(lead_run_m >= 0) || !std::isfinite(lead_run_m)) throw ConfigError("lead_run_m", "must be a finite length >= 0 m");
  require_cells("nx", nx);
  require_cells("ny", ny);
  require_cells("nz", nz);
  TriangleMesh m;
  m.name = name;
  // Bottom grid: vertex (i, j) at index j (nx + 1) + i.
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) m.vertices.push_back({length_m * i / nx, width_m * j / ny, bottom_z_m});
  auto bottom = [nx](int i, int j) { return j * (nx + 1) + i; };
  // Leading face rows k = 1..nz (row 0 is the bottom grid's i = 0 column).
  const int front_start = static_cast<int>(m.vertices.size());
  for (int k = 1; k <= nz; ++k)
    for (int j = 0; j <= ny; ++j) m.vertices.push_back({-lead_run_m * k / nz, width_m * j / ny, bottom_z_m + front_height_m * k / nz});
  auto front = [&](int j, int k) { return k == 0 ? bottom(0, j) : front_start + (k - 1) * (ny + 1) + j; };
  // Bottom face, normal -z: counter-clockwise seen from below.
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int v00 = bottom(i, j), v10 = bottom(i + 1, j), v11 = bottom(i + 1, j + 1), v01 = bottom(i, j + 1);
      m.triangles.push_back({v00, v11, v10});
      m.triangles.push_back({v00, v01, v11});
    }
  // Leading face, normal along (-dz, 0, -run) dy: (b - a) x (c - a) for a = (j, k), b = (j, k+1), c = (j+1, k+1).
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      const int w00 = front(j, k), wy = front(j + 1, k), wz = front(j, k + 1), wyz = front(j + 1, k + 1);
      m.triangles.push_back({w00, wz, wyz});
      m.triangles.push_back({w00, wyz, wy});
    }
  m.build_topology();
  return m;
}

}  // namespace regocal
