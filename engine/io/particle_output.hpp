#pragma once
// Particle and wall state as files people open: CSV (one particle per line) and legacy VTK
// POLYDATA (points with radius, velocity, id: in ParaView use a Glyph filter, sphere, scale by radius).
#include <string>

#include "engine/system/system.hpp"

namespace regocal {

void write_particles_csv(const std::string& path, const Particles& p);
void write_particles_vtk(const std::string& path, const Particles& p);
// Planes (as square patches of the given half size, or their finite plate) and cylinders as
// triangulated surfaces in one VTK file; meshes are written by io/mesh_vtk.hpp.
void write_walls_vtk(const std::string& path, const std::vector<PlaneWall>& planes,
                     const std::vector<CylinderWall>& cylinders, double plane_half_size_m);
// "t = 0.100 s  KE = 1.2e-06 J  contacts = 5321  max overlap/r = 0.012": the log line per interval.
std::string state_log_line(const System& s);

}  // namespace regocal
