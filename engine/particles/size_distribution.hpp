#pragma once
// Particle size distributions, read from config `size_distribution`:
//   {"kind": "monodisperse", "radius_m": r}
//   {"kind": "uniform", "min_radius_m": a, "max_radius_m": b}            (uniform in radius)
//   {"kind": "lognormal", "median_radius_m": r50, "sigma_ln": s, "min_radius_m": a, "max_radius_m": b}
//   {"kind": "sieve", "diameters_m": [...], "cumulative_mass_fraction": [...]}  (sieve curve: mass passing)
// A sieve curve is a mass distribution; particles are drawn by number, so its density is divided by
// d^3 before sampling (a mass fraction of fines holds many more particles than the same mass of coarse).
#include <random>
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"

namespace regocal {

class SizeDistribution {
 public:
  static SizeDistribution from_config(const FieldReader& r);
  static SizeDistribution monodisperse(double radius_m);
  double sample_radius_m(std::mt19937_64& rng) const;
  double min_radius_m() const { return min_r_; }
  double max_radius_m() const { return max_r_; }
  // Number-weighted mean of r^3, for estimating how many particles fill a volume.
  double mean_cubed_radius_m3() const;

 private:
  std::string kind_;
  double a_ = 0, b_ = 0, median_ = 0, sigma_ = 0, min_r_ = 0, max_r_ = 0;
  std::vector<double> table_radius_m_, table_number_cdf_;  // sieve, as number CDF on fine bins
};

}  // namespace regocal
