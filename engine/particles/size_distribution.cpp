#include "engine/particles/size_distribution.hpp"

#include <algorithm>
#include <cmath>

namespace regocal {

SizeDistribution SizeDistribution::monodisperse(double radius_m) {
  SizeDistribution d;
  d.kind_ = "monodisperse";
  d.a_ = d.min_r_ = d.max_r_ = radius_m;
  return d;
}

SizeDistribution SizeDistribution::from_config(const FieldReader& r) {
  SizeDistribution d;
  d.kind_ = r.text("kind", {"monodisperse", "uniform", "lognormal", "sieve"});
  const Range radius = closed(1e-7, 1.0);
  if (d.kind_ == "monodisperse") {
    d.a_ = d.min_r_ = d.max_r_ = r.number("radius_m", radius);
  } else if (d.kind_ == "uniform") {
    d.min_r_ = d.a_ = r.number("min_radius_m", radius);
    d.max_r_ = d.b_ = r.number("max_radius_m", closed(d.a_, 1.0));
  } else if (d.kind_ == "lognormal") {
    d.median_ = r.number("median_radius_m", radius);
    d.sigma_ = r.number("sigma_ln", closed(0.0, 2.0));
    d.min_r_ = r.number("min_radius_m", closed(1e-7, d.median_), d.median_ * std::exp(-3 * d.sigma_));
    d.max_r_ = r.number("max_radius_m", closed(d.median_, 1.0), d.median_ * std::exp(3 * d.sigma_));
  } else {
    auto dia = r.numbers("diameters_m", closed(2e-7, 2.0), 2, 200);
    auto cum = r.numbers("cumulative_mass_fraction", closed(0.0, 1.0), dia.size(), dia.size());
    for (size_t i = 1; i < dia.size(); ++i) {
      if (!(dia[i] > dia[i - 1])) r.fail("diameters_m", "must be strictly increasing");
      if (cum[i] < cum[i - 1]) r.fail("cumulative_mass_fraction", "must be non-decreasing");
    }
    if (cum.front() != 0.0 || cum.back() != 1.0) {
      r.fail("cumulative_mass_fraction", "must start at 0 and end at 1 (mass passing each sieve)");
    }
    // Number density on fine sub-bins: mass in bin / (volume of a particle at the bin centre).
    const int sub = 20;
    double total = 0;
    for (size_t i = 1; i < dia.size(); ++i) {
      for (int k = 0; k < sub; ++k) {
        double d0 = dia[i - 1] + (dia[i] - dia[i - 1]) * k / sub;
        double d1 = dia[i - 1] + (dia[i] - dia[i - 1]) * (k + 1) / sub;
        double mass = (cum[i] - cum[i - 1]) / sub;
        double dc = 0.5 * (d0 + d1);
        total += mass / (dc * dc * dc);
        d.table_radius_m_.push_back(0.5 * d1);
        d.table_number_cdf_.push_back(total);
      }
    }
    for (auto& c : d.table_number_cdf_) c /= total;
    d.min_r_ = 0.5 * dia.front();
    d.max_r_ = 0.5 * dia.back();
  }
  return d;
}

double SizeDistribution::sample_radius_m(std::mt19937_64& rng) const {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (kind_ == "monodisperse") return a_;
  if (kind_ == "uniform") return a_ + (b_ - a_) * u(rng);
  if (kind_ == "lognormal") {
    std::normal_distribution<double> n(0.0, 1.0);
    for (;;) {
      double r = median_ * std::exp(sigma_ * n(rng));
      if (r >= min_r_ && r <= max_r_) return r;
    }
  }
  // sieve: invert the piecewise-linear number CDF
  double x = u(rng);
  auto it = std::lower_bound(table_number_cdf_.begin(), table_number_cdf_.end(), x);
  size_t k = std::min<size_t>(it - table_number_cdf_.begin(), table_number_cdf_.size() - 1);
  double c0 = k == 0 ? 0.0 : table_number_cdf_[k - 1];
  double r0 = k == 0 ? min_r_ : table_radius_m_[k - 1];
  double c1 = table_number_cdf_[k], r1 = table_radius_m_[k];
  return c1 > c0 ? r0 + (r1 - r0) * (x - c0) / (c1 - c0) : r1;
}

double SizeDistribution::mean_cubed_radius_m3() const {
  std::mt19937_64 rng(12345);
  if (kind_ == "monodisperse") return a_ * a_ * a_;
  double s = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    double r = sample_radius_m(rng);
    s += r * r * r;
  }
  return s / n;
}

}  // namespace regocal
