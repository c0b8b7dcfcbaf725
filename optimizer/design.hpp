#pragma once
// Space-filling designs for the start of a calibration: seeded Latin hypercubes on the unit box.
#include <Eigen/Dense>
#include <cstdint>

namespace regocal {

// n points in [0,1]^d, one per stratum of width 1/n in every coordinate (a Latin hypercube),
// jittered inside the strata. `candidates` hypercubes are drawn and the one with the largest
// smallest pairwise distance (maximin) is returned, which avoids clumped designs. Rows = points.
Eigen::MatrixXd latin_hypercube(int n, int d, uint64_t seed, int candidates = 20);

// Smallest Euclidean distance between two rows (infinity for fewer than two rows).
double min_pairwise_distance(const Eigen::MatrixXd& points);

}  // namespace regocal
