#include "engine/walls/stl.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "engine/config/config_reader.hpp"

namespace regocal {

static_assert(std::endian::native == std::endian::little,
              "binary STL is little-endian; this reader assumes a little-endian host");

namespace {

[[noreturn]] void stl_fail(const std::string& path, const std::string& what) {
  throw std::runtime_error("STL file '" + path + "': " + what);
}

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) stl_fail(path, "cannot open for reading");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// ASCII STL: solid name / facet normal nx ny nz / outer loop / vertex x y z (x3) / endloop /
// endfacet / endsolid. Several solids in one file are concatenated.
void parse_ascii(const std::string& path, const std::string& text, std::vector<Vec3>& soup) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0, in_loop = 0;
  bool seen_solid = false;
  while (std::getline(in, line)) {
    ++line_no;
    std::istringstream ls(line);
    std::string word;
    if (!(ls >> word)) continue;
    auto where = [&] { return "line " + std::to_string(line_no) + ": "; };
    if (word == "solid") {
      seen_solid = true;
    } else if (word == "vertex") {
      if (!in_loop) stl_fail(path, where() + "'vertex' outside 'outer loop'");
      Vec3 v;
      std::string xs, ys, zs;
      if (!(ls >> xs >> ys >> zs)) stl_fail(path, where() + "'vertex' needs 3 numbers");
      try {
        size_t used = 0;
        v.x = std::stod(xs, &used);
        if (used != xs.size()) throw std::invalid_argument(xs);
        v.y = std::stod(ys, &used);
        if (used != ys.size()) throw std::invalid_argument(ys);
        v.z = std::stod(zs, &used);
        if (used != zs.size()) throw std::invalid_argument(zs);
      } catch (const std::exception&) {
        stl_fail(path, where() + "bad number in '" + line + "'");
      }
      if (!is_finite(v)) stl_fail(path, where() + "non-finite vertex coordinate");
      soup.push_back(v);
      ++in_loop;
    } else if (word == "outer") {
      in_loop = 1;
    } else if (word == "endloop") {
      if (in_loop != 4) {
        stl_fail(path, where() + "facet has " + std::to_string(in_loop - 1) +
                           " vertices, exactly 3 allowed");
      }
      in_loop = 0;
    } else if (word == "facet" || word == "endfacet" || word == "endsolid") {
      // facet normals are recomputed from the vertex order
    } else {
      stl_fail(path, where() + "unexpected keyword '" + word + "'");
    }
  }
  if (!seen_solid) stl_fail(path, "ASCII STL without 'solid'");
  if (in_loop) stl_fail(path, "ends inside a facet");
}

void parse_binary(const std::string& text, std::vector<Vec3>& soup) {
  uint32_t n = 0;
  std::memcpy(&n, text.data() + 80, 4);
  soup.reserve(3 * static_cast<size_t>(n));
  for (uint32_t f = 0; f < n; ++f) {
    const char* rec = text.data() + 84 + 50 * static_cast<size_t>(f);
    float xyz[12];
    std::memcpy(xyz, rec, sizeof xyz);  // normal (ignored) then 3 vertices
    for (int k = 1; k <= 3; ++k) soup.push_back({xyz[3 * k], xyz[3 * k + 1], xyz[3 * k + 2]});
  }
}

struct CellKey {
  long long i, j, k;
  bool operator==(const CellKey&) const = default;
};
struct CellHash {
  size_t operator()(const CellKey& c) const {
    return static_cast<size_t>(c.i * 73856093LL ^ c.j * 19349663LL ^ c.k * 83492791LL);
  }
};

}  // namespace

TriangleMesh load_stl(const std::string& path, const StlOptions& options, StlStats* stats) {
  if (!(options.scale > 0) || !std::isfinite(options.scale)) {
    throw ConfigError("scale", "STL scale must be finite and in (0, inf), got " +
                                   std::to_string(options.scale));
  }
  if (!(options.merge_tolerance_rel >= 0) || !(options.merge_tolerance_rel < 1e-2)) {
    throw ConfigError("merge_tolerance_rel", "must be in [0, 0.01), got " +
                                                 std::to_string(options.merge_tolerance_rel));
  }
  const std::string text = read_all(path);
  std::vector<Vec3> soup;
  bool binary = false;
  if (text.size() >= 84) {
    uint32_t n = 0;
    std::memcpy(&n, text.data() + 80, 4);
    binary = 84 + 50 * static_cast<uint64_t>(n) == text.size();
  }
  if (binary) {
    parse_binary(text, soup);
  } else {
    size_t first = text.find_first_not_of(" \t\r\n");
    if (first == std::string::npos || text.compare(first, 5, "solid") != 0) {
      std::string detail = "not ASCII (does not start with 'solid') and not binary";
      if (text.size() >= 84) {
        uint32_t n = 0;
        std::memcpy(&n, text.data() + 80, 4);
        detail += " (size " + std::to_string(text.size()) + " bytes, but header count " +
                  std::to_string(n) + " facets needs 84 + 50*n = " +
                  std::to_string(84 + 50 * static_cast<uint64_t>(n)) + ")";
      } else {
        detail += " (only " + std::to_string(text.size()) + " bytes; binary needs >= 84)";
      }
      stl_fail(path, detail);
    }
    parse_ascii(path, text, soup);
  }
  if (soup.empty()) stl_fail(path, "contains no facets");

  for (size_t s = 0; s < soup.size(); ++s) {
    if (!is_finite(soup[s])) stl_fail(path, "facet " + std::to_string(s / 3) + " has a non-finite vertex");
    soup[s] *= options.scale;
  }
  Aabb box{soup[0], soup[0]};
  for (const auto& v : soup) {
    box.min = {std::min(box.min.x, v.x), std::min(box.min.y, v.y), std::min(box.min.z, v.z)};
    box.max = {std::max(box.max.x, v.x), std::max(box.max.y, v.y), std::max(box.max.z, v.z)};
  }
  const double tol = options.merge_tolerance_rel * norm(box.max - box.min);

  TriangleMesh m;
  m.name = options.name.empty() ? std::filesystem::path(path).filename().string() : options.name;
  m.material = options.material;
  // Merge through a hash grid of cell size tol: a match is searched in the 27 neighbouring cells.
  std::vector<int> remap(soup.size());
  std::unordered_map<CellKey, std::vector<int>, CellHash> cells;
  const double h = tol > 0 ? tol : 1.0;
  for (size_t s = 0; s < soup.size(); ++s) {
    const Vec3& p = soup[s];
    CellKey key{static_cast<long long>(std::floor(p.x / h)),
                static_cast<long long>(std::floor(p.y / h)),
                static_cast<long long>(std::floor(p.z / h))};
    int found = -1;
    for (long long di = -1; di <= 1 && found < 0; ++di)
      for (long long dj = -1; dj <= 1 && found < 0; ++dj)
        for (long long dk = -1; dk <= 1 && found < 0; ++dk) {
          auto it = cells.find({key.i + di, key.j + dj, key.k + dk});
          if (it == cells.end()) continue;
          for (int v : it->second) {
            if (norm(m.vertices[v] - p) <= tol) {
              found = v;
              break;
            }
          }
        }
    if (found < 0) {
      found = static_cast<int>(m.vertices.size());
      m.vertices.push_back(p);
      cells[key].push_back(found);
    }
    remap[s] = found;
  }
  int dropped = 0;
  for (size_t f = 0; f < soup.size() / 3; ++f) {
    std::array<int, 3> tri{remap[3 * f], remap[3 * f + 1], remap[3 * f + 2]};
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
      ++dropped;
      continue;
    }
    m.triangles.push_back(tri);
  }
  if (m.triangles.empty()) stl_fail(path, "all facets are degenerate after vertex merging");
  if (stats) {
    stats->facets_read = static_cast<int>(soup.size() / 3);
    stats->degenerate_dropped = dropped;
    stats->binary = binary;
  }
  try {
    m.build_topology();
  } catch (const std::runtime_error& e) {
    stl_fail(path, e.what());
  }
  return m;
}

namespace {
Vec3 facet_normal(const TriangleMesh& m, int t) {
  const auto& tri = m.triangles[t];
  Vec3 c = cross(m.vertices[tri[1]] - m.vertices[tri[0]], m.vertices[tri[2]] - m.vertices[tri[0]]);
  double l = norm(c);
  return l > 0 ? c / l : Vec3{};
}
void check_scale(double scale) {
  if (!(scale > 0) || !std::isfinite(scale)) {
    throw ConfigError("scale", "STL scale must be finite and in (0, inf), got " + std::to_string(scale));
  }
}
}  // namespace

void save_stl_ascii(const TriangleMesh& mesh, const std::string& path, double scale) {
  check_scale(scale);
  std::ofstream out(path);
  if (!out) stl_fail(path, "cannot open for writing");
  const std::string name = mesh.name.empty() ? "regocal" : mesh.name;
  out << "solid " << name << "\n" << std::setprecision(17);
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    Vec3 n = facet_normal(mesh, t);
    out << "  facet normal " << n.x << ' ' << n.y << ' ' << n.z << "\n    outer loop\n";
    for (int k = 0; k < 3; ++k) {
      Vec3 v = mesh.vertices[mesh.triangles[t][k]] / scale;
      out << "      vertex " << v.x << ' ' << v.y << ' ' << v.z << "\n";
    }
    out << "    endloop\n  endfacet\n";
  }
  out << "endsolid " << name << "\n";
  if (!out) stl_fail(path, "write failed");
}

void save_stl_binary(const TriangleMesh& mesh, const std::string& path, double scale) {
  check_scale(scale);
  std::ofstream out(path, std::ios::binary);
  if (!out) stl_fail(path, "cannot open for writing");
  char header[80] = {};
  const std::string h = "regocal binary STL " + mesh.name;
  std::memcpy(header, h.data(), std::min<size_t>(h.size(), 80));
  out.write(header, 80);
  const uint32_t n = static_cast<uint32_t>(mesh.triangle_count());
  out.write(reinterpret_cast<const char*>(&n), 4);
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    float rec[12];
    Vec3 nn = facet_normal(mesh, t);
    rec[0] = static_cast<float>(nn.x);
    rec[1] = static_cast<float>(nn.y);
    rec[2] = static_cast<float>(nn.z);
    for (int k = 0; k < 3; ++k) {
      Vec3 v = mesh.vertices[mesh.triangles[t][k]] / scale;
      rec[3 + 3 * k] = static_cast<float>(v.x);
      rec[4 + 3 * k] = static_cast<float>(v.y);
      rec[5 + 3 * k] = static_cast<float>(v.z);
    }
    out.write(reinterpret_cast<const char*>(rec), sizeof rec);
    const uint16_t attr = 0;
    out.write(reinterpret_cast<const char*>(&attr), 2);
  }
  if (!out) stl_fail(path, "write failed");
}

}  // namespace regocal
