// CSV and SVG of a heap read-out (engine/readout/heap_output).
#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "engine/readout/heap_output.hpp"
#include "engine/readout/synthetic_heap.hpp"

using namespace regocal;

namespace {
std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
size_t count_of(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}
}  // namespace

TEST_CASE("readout: heap profile CSV has a header and one row per envelope bin", "[readout]") {
  auto heap = make_synthetic_cone(35.0, 20e-3, 0.5e-3, 1);
  auto r = read_repose_angles(heap, {});
  const std::string path = "readout_heap_profile_test.csv";
  write_heap_profile_csv(path, r);
  std::string text = slurp(path);
  std::istringstream lines(text);
  std::string header;
  std::getline(lines, header);
  CHECK(header == "radius_m,height_m,min_height_m,max_height_m,sectors");
  size_t rows = 0;
  std::string line;
  double first_height = -1, last_height = -1;
  while (std::getline(lines, line)) {
    ++rows;
    CHECK(count_of(line, ",") == 4);
    double rad, h;
    REQUIRE(std::sscanf(line.c_str(), "%lf,%lf", &rad, &h) == 2);
    if (rows == 1) first_height = h;
    last_height = h;
  }
  CHECK(rows == r.profile_radius_m.size());
  CHECK(rows >= 15);  // 20 mm / 1 mm bins
  CHECK(first_height > 10e-3);  // apex of a 14 mm cone
  CHECK(last_height < 2e-3);    // foot
  std::remove(path.c_str());
}

TEST_CASE("readout: heap SVG shows particles, envelope and fitted lines with angles", "[readout]") {
  auto heap = make_synthetic_cone(35.0, 20e-3, 0.5e-3, 1);
  auto r = read_repose_angles(heap, {});
  const std::string path = "readout_heap_test.svg";
  write_heap_svg(path, heap, r);
  std::string svg = slurp(path);
  CHECK(svg.rfind("<svg", 0) == 0);
  CHECK(svg.find("</svg>") != std::string::npos);
  CHECK(count_of(svg, "<polyline") >= 7);  // band x2, envelope, bottom, top, cone, side x2
  CHECK(count_of(svg, "<circle") >= 2000);  // particle dots
  char bottom[64];
  std::snprintf(bottom, sizeof bottom, "bottom fit %.2f deg", r.bottom_deg);
  CHECK(svg.find(bottom) != std::string::npos);
  CHECK(svg.find("h/r cone") != std::string::npos);
  CHECK_THROWS_AS(write_heap_svg("/nonexistent-dir/x.svg", heap, r), std::runtime_error);
  std::remove(path.c_str());
}
