#pragma once
// Simple analytic meshes for walls and tests. Builders return a mesh with topology built.
#include "engine/walls/triangle_mesh.hpp"

namespace regocal {

// Axis-aligned rectangle lx x ly (m) in the plane z = center.z, split into nx x ny cells of two
// triangles each (2*nx*ny triangles, all cell diagonals from (x-,y-) to (x+,y+), so an interior
// vertex has 6 triangles). normal_up: normals +z, else -z. Throws ConfigError for lx, ly <= 0 or
// nx, ny < 1.
TriangleMesh make_plate(const Vec3& center, double lx_m, double ly_m, int nx, int ny,
                        bool normal_up = true, const std::string& name = "plate");

// Closed axis-aligned box [min, max], each face an n_per_edge x n_per_edge grid (12 n^2 triangles),
// vertices shared along the box edges. Normals point out of the box, or into it with
// inward_normals (a container the particles are inside; the wall material is then outside).
TriangleMesh make_box(const Vec3& min_m, const Vec3& max_m, int n_per_edge, bool inward_normals,
                      const std::string& name = "box");

}  // namespace regocal
