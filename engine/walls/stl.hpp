#pragma once
// STL reading and writing for mesh walls. STL stores a triangle soup; the reader merges coincident
// vertices so neighbouring triangles share edges and vertices (needed for contact de-duplication
// and for wear to move a shared vertex once).
#include <string>

#include "engine/walls/triangle_mesh.hpp"

namespace regocal {

struct StlOptions {
  double scale = 1.0;                 // file units -> m (1 for metres, 1e-3 for a file in mm)
  double merge_tolerance_rel = 1e-6;  // vertices closer than this x bbox diagonal are one vertex
  std::string name;                   // mesh name; empty -> the file name
  std::string material;
};

struct StlStats {
  int facets_read = 0;
  int degenerate_dropped = 0;  // facets that collapsed (repeated vertex) after merging
  bool binary = false;
};

// Reads ASCII or binary STL. Binary is recognised by its size (84 + 50 n bytes, n from the header),
// so a binary file whose header starts with "solid" is still read as binary. Facet normals in the
// file are ignored: orientation comes from the vertex order (counter-clockwise = outward), as the
// STL format specifies. Throws std::runtime_error naming the file and the problem; ConfigError for
// a bad option. The returned mesh has its topology built.
TriangleMesh load_stl(const std::string& path, const StlOptions& options = {},
                      StlStats* stats = nullptr);

// Writes in metres divided by `scale` (so a mesh loaded with scale s round-trips with scale s).
void save_stl_ascii(const TriangleMesh& mesh, const std::string& path, double scale = 1.0);
void save_stl_binary(const TriangleMesh& mesh, const std::string& path, double scale = 1.0);

}  // namespace regocal
