#pragma once
// A self-contained SVG picture of a worn surface: triangles projected onto the plane perpendicular
// to a view axis, filled by a colour map of wear depth, with axes in mm and a colour bar in um.
#include <string>

#include "engine/walls/triangle_mesh.hpp"
#include "engine/wear/archard.hpp"

namespace regocal {

struct WearMapOptions {
  Vec3 view_axis{0, 0, 1};       // the viewer looks along -view_axis (sees faces whose normal . axis > 0)
  bool front_facing_only = true;  // skip triangles facing away from the viewer
  int width_px = 800;
  std::string title;
};

// Throws ConfigError for a zero view axis or width_px outside [200, 10000]; std::runtime_error
// naming the file on an I/O failure.
void write_wear_map_svg(const std::string& path, const TriangleMesh& mesh, const WearState& wear,
                        const WearMapOptions& options = {});

}  // namespace regocal
