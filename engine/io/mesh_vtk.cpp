#include "engine/io/mesh_vtk.hpp"

#include <fstream>
#include <limits>
#include <stdexcept>

namespace regocal {

void write_mesh_vtk(const std::string& path, const TriangleMesh& mesh, const WearState* wear) {
  if (wear && (wear->wear_volume_m3.size() != mesh.triangles.size() ||
               wear->vertex_depth_m.size() != mesh.vertices.size())) {
    throw std::invalid_argument("write_mesh_vtk: wear state does not match mesh '" + mesh.name + "'");
  }
  std::ofstream out(path);
  if (!out) throw std::runtime_error("VTK file '" + path + "': cannot open for writing");
  out.precision(std::numeric_limits<double>::max_digits10);
  // The title line is free text of at most 256 characters without a newline.
  std::string title = "regocal mesh " + mesh.name + " material " + mesh.material;
  for (char& c : title) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  if (title.size() > 255) title.resize(255);
  const int nv = mesh.vertex_count(), nt = mesh.triangle_count();
  out << "# vtk DataFile Version 3.0\n" << title << "\nASCII\nDATASET POLYDATA\n";
  out << "POINTS " << nv << " double\n";
  for (const auto& v : mesh.vertices) out << v.x << ' ' << v.y << ' ' << v.z << '\n';
  out << "POLYGONS " << nt << ' ' << 4 * nt << '\n';
  for (const auto& t : mesh.triangles) out << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';

  auto scalars = [&](const char* name, const std::vector<double>& values) {
    out << "SCALARS " << name << " double 1\nLOOKUP_TABLE default\n";
    for (double v : values) out << v << '\n';
  };
  out << "CELL_DATA " << nt << '\n';
  scalars("area_m2", mesh.areas_m2);
  if (wear) {
    scalars("shear_work_J", wear->shear_work_J);
    if (wear->rolling_work_J.size() == wear->shear_work_J.size()) scalars("rolling_work_J", wear->rolling_work_J);
    scalars("normal_impulse_N_s", wear->normal_impulse_N_s);
    scalars("wear_volume_m3", wear->wear_volume_m3);
    scalars("wear_depth_m", triangle_wear_depth_m(mesh, *wear));
  }
  out << "NORMALS normal double\n";
  for (const auto& n : mesh.normals) out << n.x << ' ' << n.y << ' ' << n.z << '\n';
  if (wear) {
    out << "POINT_DATA " << nv << '\n';
    scalars("vertex_wear_depth_m", wear->vertex_depth_m);
  }
  out.flush();
  if (!out) throw std::runtime_error("VTK file '" + path + "': write failed");
}

}  // namespace regocal
