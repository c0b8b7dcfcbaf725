// STL round trips (ASCII and binary) keep shared topology; malformed files are named in errors.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "engine/config/config_reader.hpp"
#include "engine/walls/mesh_builders.hpp"
#include "engine/walls/stl.hpp"
#include "tests/support/scratch_dir.hpp"

using namespace regocal;
namespace fs = std::filesystem;

namespace {
// One scratch directory for the file's tests, removed when the test binary exits.
fs::path temp_file(const std::string& name) {
  static const test::ScratchDir dir("regocal-mesh-stl");
  return dir.file(name);
}
double max_vertex_gap(const TriangleMesh& a, const TriangleMesh& b) {
  // Same vertex order is not guaranteed by the format; compare each vertex to its nearest.
  double worst = 0;
  for (const auto& p : a.vertices) {
    double best = INFINITY;
    for (const auto& q : b.vertices) best = std::min(best, norm(p - q));
    worst = std::max(worst, best);
  }
  return worst;
}
}  // namespace

TEST_CASE("STL ASCII and binary round trip of a closed box", "[mesh][stl]") {
  TriangleMesh box = make_box({-0.01, -0.02, 0.0}, {0.01, 0.02, 0.005}, 3, false, "pin");
  for (bool binary : {false, true}) {
    const fs::path f = temp_file(binary ? "box_bin.stl" : "box_ascii.stl");
    // Written in mm, read back with the mm -> m scale.
    if (binary) save_stl_binary(box, f.string(), 1e-3);
    else save_stl_ascii(box, f.string(), 1e-3);
    StlOptions opt;
    opt.scale = 1e-3;
    opt.material = "steel";
    StlStats stats;
    TriangleMesh m = load_stl(f.string(), opt, &stats);
    REQUIRE(stats.binary == binary);
    REQUIRE(stats.facets_read == 108);
    REQUIRE(stats.degenerate_dropped == 0);
    REQUIRE(m.triangle_count() == 108);
    REQUIRE(m.vertex_count() == 6 * 9 + 2);  // 324 soup vertices merged back to 56
    REQUIRE(m.edge_count() == 162);
    std::string why;
    REQUIRE(mesh_is_closed_and_consistent(m, &why));
    REQUIRE(m.material == "steel");
    REQUIRE(m.name == f.filename().string());
    // float precision in binary (about 1e-7 relative of 20 mm), full precision in ASCII
    REQUIRE(max_vertex_gap(m, box) < (binary ? 1e-8 : 1e-15));
    REQUIRE(m.enclosed_volume_m3() == Approx(box.enclosed_volume_m3()).epsilon(binary ? 1e-6 : 1e-13));
  }
}

TEST_CASE("binary STL whose header starts with 'solid' is read as binary", "[mesh][stl]") {
  TriangleMesh plate = make_plate({0, 0, 0}, 0.1, 0.1, 2, 2, true);
  const fs::path f = temp_file("solid_header.stl");
  save_stl_binary(plate, f.string());
  {
    std::fstream io(f, std::ios::in | std::ios::out | std::ios::binary);
    io.write("solid plate", 11);
  }
  StlStats stats;
  TriangleMesh m = load_stl(f.string(), {}, &stats);
  REQUIRE(stats.binary);
  REQUIRE(m.triangle_count() == 8);
  REQUIRE(m.vertex_count() == 9);
  int six = 0;  // the plate's one interior vertex is shared by 6 triangles again
  for (int v = 0; v < m.vertex_count(); ++v) six += m.triangles_of_vertex(v).size() == 6;
  REQUIRE(six == 1);
  REQUIRE(m.edge_count() == plate.edge_count());
}

TEST_CASE("malformed STL files give errors naming the file and the problem", "[mesh][stl]") {
  TriangleMesh plate = make_plate({0, 0, 0}, 0.1, 0.1, 1, 1, true);
  const fs::path f = temp_file("truncated.stl");
  save_stl_binary(plate, f.string());
  fs::resize_file(f, fs::file_size(f) - 1);
  REQUIRE_THROWS_WITH(load_stl(f.string()),
                      Catch::Contains("truncated.stl") && Catch::Contains("84 + 50*n"));

  const fs::path g = temp_file("bad_number.stl");
  {
    std::ofstream out(g);
    out << "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 zero\nvertex 0 1 0\n"
           "endloop\nendfacet\nendsolid x\n";
  }
  REQUIRE_THROWS_WITH(load_stl(g.string()), Catch::Contains("bad_number.stl") && Catch::Contains("line 5"));

  const fs::path h = temp_file("two_vertices.stl");
  {
    std::ofstream out(h);
    out << "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\n";
  }
  REQUIRE_THROWS_WITH(load_stl(h.string()), Catch::Contains("exactly 3"));
  REQUIRE_THROWS_WITH(load_stl(temp_file("missing.stl").string()), Catch::Contains("cannot open"));
  StlOptions bad;
  bad.scale = -1;
  REQUIRE_THROWS_AS(load_stl(g.string(), bad), ConfigError);
}

TEST_CASE("STL facets that collapse after vertex merging are dropped and counted", "[mesh][stl]") {
  const fs::path f = temp_file("sliver.stl");
  {
    std::ofstream out(f);
    out.precision(17);
    // A unit triangle plus a sliver whose two vertices differ by 1e-12 m (< 1e-6 * bbox diagonal).
    out << "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
           "endloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1e-12 0\n"
           "vertex 0 1 0\nendloop\nendfacet\nendsolid s\n";
  }
  StlStats stats;
  TriangleMesh m = load_stl(f.string(), {}, &stats);
  REQUIRE(stats.facets_read == 2);
  REQUIRE(stats.degenerate_dropped == 1);
  REQUIRE(m.triangle_count() == 1);
  REQUIRE(m.vertex_count() == 3);
}
