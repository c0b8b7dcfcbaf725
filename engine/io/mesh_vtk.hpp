#pragma once
// Legacy VTK (ASCII POLYDATA) of a mesh wall, with its wear fields, for ParaView.
#include <string>

#include "engine/walls/triangle_mesh.hpp"
#include "engine/wear/archard.hpp"

namespace regocal {

// CELL_DATA: area_m2, and with `wear`: shear_work_J, rolling_work_J, normal_impulse_N_s, wear_volume_m3,
// wear_depth_m (mean recession of the triangle's vertices); POINT_DATA with `wear`:
// vertex_wear_depth_m. Throws std::runtime_error naming the file on an I/O failure.
void write_mesh_vtk(const std::string& path, const TriangleMesh& mesh,
                    const WearState* wear = nullptr);

}  // namespace regocal
