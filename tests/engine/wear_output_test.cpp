// VTK and SVG output of a worn mesh: files parse and carry the right counts and values.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/io/mesh_vtk.hpp"
#include "engine/walls/mesh_builders.hpp"
#include "engine/wear/wear_map_svg.hpp"
#include "tests/support/scratch_dir.hpp"

using namespace regocal;
namespace fs = std::filesystem;

namespace {
// One scratch directory for the file's tests, removed when the test binary exits.
fs::path temp_file(const std::string& name) {
  static const test::ScratchDir dir("regocal-wear-output");
  return dir.file(name);
}
std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}
struct Worn {
  TriangleMesh mesh;
  WearState state;
};
Worn worn_plate() {
  Worn w{make_plate({0.0, 0.0, 0.0}, 0.02, 0.01, 8, 4, true, "disc"), {}};
  w.state = WearState(w.mesh);
  // Wear on the first 8 triangles (one strip at y < -2.5 mm); the rest stays unworn.
  for (int t = 0; t < 8; ++t) w.state.accumulate(t, 0.1 * (t % 5), 1e-3);
  WearModel m;
  m.volume_per_shear_work_m3_J = 1e-12;
  apply_wear(w.mesh, w.state, m);
  return w;
}
}  // namespace

TEST_CASE("legacy VTK polydata of a worn mesh parses with consistent counts", "[wear][vtk]") {
  Worn w = worn_plate();
  const fs::path f = temp_file("disc.vtk");
  write_mesh_vtk(f.string(), w.mesh, &w.state);
  std::ifstream in(f);
  std::string line;
  std::getline(in, line);
  REQUIRE(line == "# vtk DataFile Version 3.0");
  std::getline(in, line);
  REQUIRE(line.find("disc") != std::string::npos);
  std::getline(in, line);
  REQUIRE(line == "ASCII");
  std::getline(in, line);
  REQUIRE(line == "DATASET POLYDATA");
  std::string word, type;
  int n = 0;
  in >> word >> n >> type;
  REQUIRE(word == "POINTS");
  REQUIRE(n == w.mesh.vertex_count());
  std::vector<Vec3> pts(n);
  for (auto& p : pts) in >> p.x >> p.y >> p.z;
  REQUIRE(norm(pts[7] - w.mesh.vertices[7]) == 0.0);  // full precision
  int nt = 0, size = 0;
  in >> word >> nt >> size;
  REQUIRE(word == "POLYGONS");
  REQUIRE(nt == w.mesh.triangle_count());
  REQUIRE(size == 4 * nt);
  for (int t = 0; t < nt; ++t) {
    int k, a, b, c;
    in >> k >> a >> b >> c;
    REQUIRE(k == 3);
    REQUIRE((a == w.mesh.triangles[t][0] && b == w.mesh.triangles[t][1] && c == w.mesh.triangles[t][2]));
  }
  in >> word >> n;
  REQUIRE(word == "CELL_DATA");
  REQUIRE(n == nt);
  // Read every SCALARS block that follows and check the wear ones.
  std::map<std::string, std::vector<double>> fields;
  while (in >> word) {
    if (word == "SCALARS") {
      std::string name, dtype, lt, def;
      int comps;
      in >> name >> dtype >> comps >> lt >> def;
      REQUIRE(lt == "LOOKUP_TABLE");
      const int count_values = fields.count("vertex_wear_depth_m") || name == "vertex_wear_depth_m"
                                   ? w.mesh.vertex_count() : nt;
      std::vector<double> v(count_values);
      for (auto& x : v) in >> x;
      REQUIRE(in.good());
      fields[name] = v;
    } else if (word == "NORMALS") {
      in >> word >> type;
      for (int t = 0; t < nt; ++t) { double a, b, c; in >> a >> b >> c; REQUIRE(c == Approx(1.0)); }
    } else if (word == "POINT_DATA") {
      in >> n;
      REQUIRE(n == w.mesh.vertex_count());
    }
  }
  for (const char* name : {"area_m2", "shear_work_J", "wear_volume_m3", "wear_depth_m", "vertex_wear_depth_m"}) {
    INFO(name);
    REQUIRE(fields.count(name) == 1);
  }
  double vol = 0;
  for (double v : fields["wear_volume_m3"]) vol += v;
  REQUIRE(vol == Approx(summarize_wear(w.mesh, w.state).total_volume_m3).epsilon(1e-12));
  REQUIRE(fields["shear_work_J"][3] == Approx(0.3).epsilon(1e-15));
  REQUIRE(fields["vertex_wear_depth_m"].size() == w.state.vertex_depth_m.size());
}

TEST_CASE("SVG wear map: one polygon per visible triangle, axes in mm, colour bar", "[wear][svg]") {
  Worn w = worn_plate();
  const fs::path f = temp_file("disc.svg");
  write_wear_map_svg(f.string(), w.mesh, w.state, {});
  const std::string svg = slurp(f);
  REQUIRE(svg.rfind("<?xml", 0) == 0);
  REQUIRE(svg.find("</svg>") != std::string::npos);
  REQUIRE(count(svg, "<polygon") == static_cast<size_t>(w.mesh.triangle_count()));
  REQUIRE(svg.find("x [mm]") != std::string::npos);
  REQUIRE(svg.find("y [mm]") != std::string::npos);
  REQUIRE(svg.find("wear depth [&#181;m]") != std::string::npos);
  // The plate spans x in [-10, 10] mm: the tick labels include both ends.
  REQUIRE(svg.find(">-10</text>") != std::string::npos);
  REQUIRE(svg.find(">10</text>") != std::string::npos);
  // Most worn triangle is drawn in the top colour of the map, the unworn ones in the bottom one.
  REQUIRE(svg.find("fill=\"#fde725\"") != std::string::npos);
  REQUIRE(svg.find("fill=\"#440154\"") != std::string::npos);
  // Looking from below, the up-facing plate is invisible.
  WearMapOptions below;
  below.view_axis = {0, 0, -1};
  write_wear_map_svg(f.string(), w.mesh, w.state, below);
  REQUIRE(count(slurp(f), "<polygon") == 0);
  WearMapOptions bad;
  bad.view_axis = {0, 0, 0};
  REQUIRE_THROWS_AS(write_wear_map_svg(f.string(), w.mesh, w.state, bad), ConfigError);
}
