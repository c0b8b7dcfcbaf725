#pragma once
// Files a person opens to check a heap read-out: the averaged profile as CSV and a side-view SVG
// with the particles, the envelope and every fitted line, so the angle can be seen, not only read.
#include <string>

#include "engine/readout/repose_angle.hpp"

namespace regocal {

// Columns: radius_m,height_m,min_height_m,max_height_m,sectors (one row per occupied radial bin;
// heights of particle tops above the plate). Throws std::runtime_error naming the path on failure.
void write_heap_profile_csv(const std::string& path, const ReposeReadout& readout);

// Side view (radius from the axis vs height above the plate, equal aspect): every particle's top
// at its radial distance as a dot (at most 4000, every k-th), the sector-averaged envelope with its
// min/max band, the bottom and top regression lines, the h/r cone line and the side-cut lines,
// angles in degrees in the legend.
void write_heap_svg(const std::string& path, const HeapParticles& particles, const ReposeReadout& readout);

}  // namespace regocal
