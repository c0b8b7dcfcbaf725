#pragma once
// The pin of the pin-on-disc slice as a triangle mesh: its worn face (bottom, normal -z, towards
// the disc) and its leading face (normal -x, against the incoming simulant), sharing the leading
// bottom edge. An open mesh: the side walls of the slice close it in y, and no particle reaches
// the top or the trailing face (the experiment checks that none gets inside).
#include "engine/walls/triangle_mesh.hpp"

namespace regocal {

// Bottom face [0, length] x [0, width] at z = bottom_z_m in nx x ny cells; leading face from the
// edge x = 0 up to bottom_z_m + front_height_m, leaning forward by lead_run_m at its top (a chamfer
// at angle atan(front_height / lead_run) to the disc; 0 = vertical), in ny x nz cells.
// The first 2 nx ny triangles are the bottom face. Topology built. Throws ConfigError naming the
// argument for a non-positive size or a cell count outside [1, 100000].
TriangleMesh make_pin_mesh(double length_m, double width_m, double front_height_m, double lead_run_m,
                           double bottom_z_m, int nx, int ny, int nz, const std::string& name = "pin");

// True when triangle t belongs to the bottom (worn) face of a mesh made by make_pin_mesh.
inline bool is_pin_face_triangle(int t, int nx, int ny) { return t < 2 * nx * ny; }

}  // namespace regocal
