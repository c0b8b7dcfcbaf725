#pragma once
// Angle-of-repose read-out of a granular heap on a flat plate (cylinder-lift test, seed 4.4.1-4.4.2).
//
// The laboratory and the seed's DEM read the angle off a heap with different operators, and the
// operator alone moves the answer by ~6 deg for the same simulant (LHS-1: 34.03 deg by h/r, Table
// 4.10; 40.09 deg by lines drawn at the bottom of photographs, Table 3.9). So every operator is
// computed here from the same heap, and a calibration compares like with like.
//
// Common ground (all heights are above the plate, of particle TOPS z + radius):
//  * Envelope (seed 4.4.2, Fig. 4.26): the plate is divided into `sectors` equal angular sectors
//    around the heap axis and radial bins of width `bin_width_m`; every (sector, bin) cell gives one
//    (radius, top) pair: by default the mean over the cell's exposed surface grains, optionally the
//    seed's highest particle (see ReposeEnvelope for why the default differs). The sector-averaged
//    envelope is, per bin, the mean over the sectors holding a particle of those (radius, top) pairs;
//    the min/max over sectors is kept as the shaded band of Fig. 4.27.
//  * The toe (one or two grains standing on the plate whatever the slope above) is left out of
//    every slope band: the lowest 1.5 grain diameters above b on heaps at least 7.5 diameters tall,
//    the lowest diameter on shorter ones. On the tall heaps a band's height range only locates it:
//    the line is fitted through every envelope point between the radii where a first fit crosses
//    the band's edges, so the roughness at the edges is not truncated (see repose_angle.cpp).
//  * Base level b: the median over sectors of the envelope in each sector's outermost occupied bin,
//    i.e. the top of the grains lying on the plate at the foot (one grain diameter without a base
//    layer; a base layer's top where there is one). The height span is (apex of the averaged
//    envelope) - b; the slope bands below are fractions of it.
//  * A sphere packing cannot fill a cone's sharp apex nor its sharp toe, so the envelope is rounded
//    there over ~1-2 grains. Reading h or r off one extreme particle would put that rounding (and
//    one grain's roughness) straight into the angle; both are therefore read by short least-squares
//    lines over several bins, as documented per field of ReposeReadout.
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace regocal {

class FieldReader;

// Particle centres and radii in metres (structure of arrays, as the engine stores them).
struct HeapParticles {
  std::vector<double> x_m, y_m, z_m, radius_m;
  size_t size() const { return x_m.size(); }
};

// What represents a (sector, radial bin) cell of the envelope.
enum class ReposeEnvelope {
  // Mean top (and mean radius) of the exposed grains in the cell: grains with no higher grain
  // within their radius horizontally, i.e. the surface layer seen from above. Unbiased by how many
  // grains a cell holds, so the envelope has the same offset from the true surface at every radius.
  kSurface,
  // The seed's literal definition: the highest particle top in the cell (and its radius). The
  // maximum of k rough surface grains rises with k, and cells hold more grains further out, so on
  // heaps a few tens of grains across this tilts the envelope (angles read ~0.5-1 deg low).
  kHighest,
};

struct ReposeReadoutOptions {
  double plate_z_m = 0.0;                  // height of the plate the heap stands on
  double axis_x_m = 0.0, axis_y_m = 0.0;   // heap axis: the lifted cylinder's axis
  bool axis_from_centroid = false;         // use the heap's volume centroid (x, y) instead
  int sectors = 20;                        // seed 4.4.2, Fig. 4.26
  ReposeEnvelope envelope = ReposeEnvelope::kSurface;
  double bin_width_m = 0.0;                // radial bin; 0 = one mean particle diameter
  // Slope bands as fractions of the height span above the base level (0 = foot, 1 = apex).
  // bottom: the lower slope from the foot inward (seed phi_bottom, the value the seed used); the
  // lowest 5 % is left out because there the toe grains rest on the plate, not on the slope.
  double bottom_band_low = 0.05, bottom_band_high = 0.60;
  // top: the upper slope below the apex cap (seed phi_top); above 0.9 the apex is rounded.
  double top_band_low = 0.50, top_band_high = 0.90;
  // surface_cone: the whole flank, fitted through every exposed grain (not the binned envelope);
  // 20 % - 80 % keeps the rounded apex and the stepped toe out.
  double cone_band_low = 0.20, cone_band_high = 0.80;
  // h is read by a line through the envelope within this fraction of the base radius of the axis.
  double apex_radius_fraction = 0.25;
  // Side view (photo method, Table 3.9): particles within this distance of the vertical plane
  // through the axis at azimuth side_azimuth_deg, each side binned by the grains' radial distance;
  // 0 = half the base radius r (a cut a few diameters wide rests each side on a few grains per
  // bin and scatters 2-3x more: see repose_angle.cpp).
  double side_half_width_m = 0.0;
  double side_azimuth_deg = 0.0;
  int min_particles = 50;  // fewer -> valid = false
};

// Reads the options from a config object (fields named as in the struct); errors name the field.
ReposeReadoutOptions read_repose_readout_options(const FieldReader& reader);

// z = intercept_m + slope * radius over [radius_min_m, radius_max_m]; angle_deg = atan(-slope).
struct FittedLine {
  double slope = 0.0, intercept_m = 0.0;
  double radius_min_m = 0.0, radius_max_m = 0.0;
  int points = 0;
  double angle_deg = 0.0;
};

struct ReposeReadout {
  bool valid = false;
  std::string reason;  // why not valid ("" when valid)
  int particle_count = 0;
  double axis_x_m = 0.0, axis_y_m = 0.0;  // the axis used
  double plate_z_m = 0.0;                 // the plate all heights are measured from
  double bin_width_m = 0.0;

  // tan(theta) = (h - b) / r (seed 4.4.1, Table 4.10 operator) with
  //   h = heap_height_m: intercept at the axis of the least-squares line through the averaged
  //       envelope over radius <= apex_radius_fraction * r (the top of the pile near the axis),
  //   b = base_level_m (see above), and
  //   r = base_radius_m: mean over sectors of the radius where the sector's envelope reaches b:
  //       every envelope point of the sector in the height band (bottom_band_low, 0.35] of the span
  //       and above the toe is carried down to b along the fitted bottom slope, and the sector's r
  //       is their mean (a sector without such points: its outermost grain's radius).
  //   Measuring h and r from the same envelope and the same level b makes the ratio independent of
  //   how far particle tops sit above or below the true surface.
  double h_over_r_deg = 0.0;
  double bottom_deg = 0.0, top_deg = 0.0;           // regression on the averaged envelope bands
  double side_left_deg = 0.0, side_right_deg = 0.0;  // bottom band of a vertical cut, each side
  // Whole-surface cone: a line through every exposed grain top whose height lies in the cone band
  // (cone_band_low..cone_band_high of the span, above the toe), i.e. the mean slope of the whole
  // flank all round the heap. Not a lab operator: the low-noise reading of the same heap.
  double surface_cone_deg = 0.0;
  double heap_height_m = 0.0, base_radius_m = 0.0, base_level_m = 0.0;
  // Which slope-band rule read this heap (see the header comment): tall heaps (span >= 7.5 mean
  // diameters) re-select their bands by radius above a 1.5-diameter toe; shorter ones select by
  // height above a one-diameter toe. A heap near the threshold can be read either way.
  bool bands_by_radius = false;
  double toe_m = 0.0;  // height above base_level_m left out of every slope band

  // Sector-averaged envelope (one entry per occupied bin).
  std::vector<double> profile_radius_m, profile_height_m, profile_min_m, profile_max_m;
  std::vector<int> profile_sectors;  // sectors contributing to each bin
  // Side-cut envelopes (radius = distance from the axis along the cut).
  std::vector<double> side_left_radius_m, side_left_height_m, side_right_radius_m, side_right_height_m;

  // Per sector (for scatter / uncertainty): bottom and top fits of each sector's own envelope.
  std::vector<double> sector_bottom_deg, sector_top_deg, sector_h_over_r_deg, sector_base_radius_m;

  FittedLine bottom_line, top_line, apex_line, side_left_line, side_right_line, surface_cone_line;
};

// Throws ConfigError for inconsistent arrays, non-finite values, radii <= 0 or bad options.
ReposeReadout read_repose_angles(const HeapParticles& particles, const ReposeReadoutOptions& options);

nlohmann::json to_json(const ReposeReadout& readout);

}  // namespace regocal
