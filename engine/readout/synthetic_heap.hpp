#pragma once
// Synthetic granular heaps with a known surface, for testing the angle-of-repose read-out and
// benchmarking it: a heap whose particle tops lie on a prescribed axisymmetric profile, so every
// read-out operator has a known answer.
#include "engine/readout/repose_angle.hpp"

#include <vector>

namespace regocal {

struct SyntheticHeapOptions {
  double axis_x_m = 0.0, axis_y_m = 0.0;  // where the heap's axis stands on the plate
  double plate_z_m = 0.0;                  // plate height (particles rest on it)
  // Surface roughness as a fraction of the particle radius: every surface particle is lowered
  // below the design surface by a uniform random amount in [0, roughness * radius].
  double roughness_fraction = 1.0;
  // A flat layer one particle thick on the plate out to this radius (0 = none). Models the grains
  // that roll off the heap and cover the plate around it.
  double base_layer_radius_m = 0.0;
};

// A heap whose particle tops follow the piecewise-linear profile height(radius) above the plate
// (profile_radius_m increasing from 0, heights >= 0; beyond the last point the height is 0).
// Packing: vertical columns of grains at Poisson-disc positions (Bridson 2007; no two columns
// closer than one diameter, so columns never overlap sideways, and there are no lattice rows), the
// first column on the axis. In each column the top grain touches the profile lowered by the
// roughness draw, the lowest grain rests on the plate, and as many grains as fit without overlap
// are spaced evenly between. A column whose (lowered) surface is below one particle diameter holds
// no grain: a grain cannot stand under a surface lower than itself, so the toe of the heap is one
// grain tall, as on a real plate.
// Deterministic for a given seed (own splitmix64 generator, identical on every platform).
HeapParticles make_synthetic_heap(const std::vector<double>& profile_radius_m,
                                  const std::vector<double>& profile_height_m, double particle_radius_m,
                                  unsigned seed, const SyntheticHeapOptions& options = {});

// A cone of the given slope angle and base radius (tops on height = tan(angle) (R - radius)).
HeapParticles make_synthetic_cone(double angle_deg, double base_radius_m, double particle_radius_m,
                                  unsigned seed, const SyntheticHeapOptions& options = {});

// A flat bed `layers` particles thick over a disc: what a heap of a frictionless material becomes.
HeapParticles make_synthetic_flat_layer(double layer_radius_m, double particle_radius_m, int layers,
                                        unsigned seed, const SyntheticHeapOptions& options = {});

}  // namespace regocal
