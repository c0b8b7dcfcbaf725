#include "engine/io/particle_output.hpp"

#include <array>
#include <cmath>
#include <sstream>

#include "engine/io/svg_plot.hpp"

namespace regocal {

void write_particles_csv(const std::string& path, const Particles& p) {
  std::ostringstream o;
  o.precision(9);
  o << "id,x_m,y_m,z_m,radius_m,vx_m_s,vy_m_s,vz_m_s,wx_rad_s,wy_rad_s,wz_rad_s,material\n";
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec3 &x = p.position_m[i], &v = p.velocity_m_s[i], &w = p.angular_velocity_rad_s[i];
    o << p.id[i] << ',' << x.x << ',' << x.y << ',' << x.z << ',' << p.radius_m[i] << ',' << v.x << ',' << v.y << ','
      << v.z << ',' << w.x << ',' << w.y << ',' << w.z << ',' << p.material[i] << '\n';
  }
  write_text_file(path, o.str());
}

void write_particles_vtk(const std::string& path, const Particles& p) {
  std::ostringstream o;
  o.precision(9);
  const std::size_t n = p.size();
  o << "# vtk DataFile Version 3.0\nregocal particles\nASCII\nDATASET POLYDATA\nPOINTS " << n << " double\n";
  for (std::size_t i = 0; i < n; ++i) o << p.position_m[i].x << ' ' << p.position_m[i].y << ' ' << p.position_m[i].z << '\n';
  o << "VERTICES " << n << ' ' << 2 * n << '\n';
  for (std::size_t i = 0; i < n; ++i) o << "1 " << i << '\n';
  o << "POINT_DATA " << n << "\nSCALARS radius_m double 1\nLOOKUP_TABLE default\n";
  for (std::size_t i = 0; i < n; ++i) o << p.radius_m[i] << '\n';
  o << "SCALARS id int 1\nLOOKUP_TABLE default\n";
  for (std::size_t i = 0; i < n; ++i) o << p.id[i] << '\n';
  o << "VECTORS velocity_m_s double\n";
  for (std::size_t i = 0; i < n; ++i) o << p.velocity_m_s[i].x << ' ' << p.velocity_m_s[i].y << ' ' << p.velocity_m_s[i].z << '\n';
  write_text_file(path, o.str());
}

void write_walls_vtk(const std::string& path, const std::vector<PlaneWall>& planes,
                     const std::vector<CylinderWall>& cylinders, double plane_half_size_m) {
  std::vector<Vec3> pts;
  std::vector<std::array<int, 3>> tris;
  auto basis = [](const Vec3& n, Vec3& u, Vec3& v) {
    Vec3 a = std::abs(n.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
    u = cross(n, a);
    u = u / norm(u);
    v = cross(n, u);
  };
  for (const auto& w : planes) {
    Vec3 u, v;
    basis(w.normal, u, v);
    double h = std::isfinite(w.extent_radius_m) ? w.extent_radius_m : plane_half_size_m;
    int b = static_cast<int>(pts.size());
    for (int k = 0; k < 4; ++k) {
      double su = (k == 0 || k == 3) ? -h : h, sv = k < 2 ? -h : h;
      pts.push_back(w.point_m + su * u + sv * v);
    }
    tris.push_back({b, b + 1, b + 2});
    tris.push_back({b, b + 2, b + 3});
  }
  for (const auto& c : cylinders) {
    Vec3 u, v;
    basis(c.axis, u, v);
    const int seg = 48;
    int b = static_cast<int>(pts.size());
    for (int k = 0; k < seg; ++k) {
      double phi = 2 * M_PI * k / seg;
      Vec3 r = c.radius_m * (std::cos(phi) * u + std::sin(phi) * v);
      pts.push_back(c.base_center_m + r);
      pts.push_back(c.base_center_m + c.height_m * c.axis + r);
    }
    for (int k = 0; k < seg; ++k) {
      int a0 = b + 2 * k, a1 = b + 2 * ((k + 1) % seg);
      tris.push_back({a0, a1, a0 + 1});
      tris.push_back({a1, a1 + 1, a0 + 1});
    }
  }
  std::ostringstream o;
  o.precision(9);
  o << "# vtk DataFile Version 3.0\nregocal walls\nASCII\nDATASET POLYDATA\nPOINTS " << pts.size() << " double\n";
  for (const auto& p : pts) o << p.x << ' ' << p.y << ' ' << p.z << '\n';
  o << "POLYGONS " << tris.size() << ' ' << 4 * tris.size() << '\n';
  for (const auto& t : tris) o << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
  write_text_file(path, o.str());
}

std::string state_log_line(const System& s) {
  std::ostringstream o;
  o.precision(4);
  o << "t = " << s.time_s() << " s  step " << s.step_count() << "  KE = " << kinetic_energy_J(s.particles())
    << " J  contacts = " << s.stats().contacts << "  max overlap/r = " << s.stats().max_overlap_ratio
    << "  particles = " << s.particles().size();
  return o.str();
}

}  // namespace regocal
