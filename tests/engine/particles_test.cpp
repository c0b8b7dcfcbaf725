#include <catch2/catch.hpp>
#include <cmath>

#include "engine/particles/insertion.hpp"

using namespace regocal;

TEST_CASE("insertion places N particles without overlap, reproducibly, inside the region", "[particles]") {
  for (auto region : {InsertionRegion::box({0, 0, 0}, {0.02, 0.02, 0.02}), InsertionRegion::cylinder(0, 0, 0.01, 0, 0.03)}) {
    Particles a, b;
    json d = {{"kind", "lognormal"}, {"median_radius_m", 5e-4}, {"sigma_ln", 0.3}};
    SizeDistribution sizes = SizeDistribution::from_config(FieldReader(d, "size_distribution", nullptr));
    insert_particles(a, region, 1500, sizes, 0, 2500, 42, "n");
    insert_particles(b, region, 1500, sizes, 0, 2500, 42, "n");
    REQUIRE(a.size() == 1500);
    double min_gap = 1;
    for (std::size_t i = 0; i < a.size(); ++i) {
      CHECK(a.position_m[i].x == b.position_m[i].x);
      for (std::size_t j = i + 1; j < a.size(); ++j)
        min_gap = std::min(min_gap, norm(a.position_m[i] - a.position_m[j]) - a.radius_m[i] - a.radius_m[j]);
      if (region.kind == InsertionRegion::Kind::Cylinder) {
        CHECK(std::hypot(a.position_m[i].x, a.position_m[i].y) + a.radius_m[i] <= 0.01 + 1e-12);
      }
    }
    CHECK(min_gap >= 0);
  }
}

TEST_CASE("too many particles for the region is an error naming the count field", "[particles]") {
  Particles p;
  CHECK_THROWS_WITH(insert_particles(p, InsertionRegion::box({0, 0, 0}, {0.01, 0.01, 0.01}), 5000,
                                     SizeDistribution::monodisperse(5e-4), 0, 2500, 1, "particles.count"),
                    Catch::Contains("particles.count") && Catch::Contains("packing fraction"));
}

TEST_CASE("size distributions: uniform bounds, lognormal median, sieve curve by mass", "[particles]") {
  std::mt19937_64 rng(1);
  json u = {{"kind", "uniform"}, {"min_radius_m", 1e-4}, {"max_radius_m", 3e-4}};
  auto du = SizeDistribution::from_config(FieldReader(u, "s", nullptr));
  double mean = 0;
  for (int i = 0; i < 20000; ++i) {
    double r = du.sample_radius_m(rng);
    REQUIRE(r >= 1e-4);
    REQUIRE(r <= 3e-4);
    mean += r / 20000;
  }
  CHECK(mean == Approx(2e-4).epsilon(0.01));
  json l = {{"kind", "lognormal"}, {"median_radius_m", 2e-4}, {"sigma_ln", 0.4}};
  auto dl = SizeDistribution::from_config(FieldReader(l, "s", nullptr));
  std::vector<double> v;
  for (int i = 0; i < 20001; ++i) v.push_back(dl.sample_radius_m(rng));
  std::nth_element(v.begin(), v.begin() + 10000, v.end());
  CHECK(v[10000] == Approx(2e-4).epsilon(0.02));
  // Sieve: half the mass below 0.2 mm diameter, half in 0.2-0.4 mm. By mass the halves are equal;
  // the sampled particles' mass below 0.2 mm must be half of the total.
  json s = {{"kind", "sieve"}, {"diameters_m", {1e-4, 2e-4, 4e-4}}, {"cumulative_mass_fraction", {0.0, 0.5, 1.0}}};
  auto ds = SizeDistribution::from_config(FieldReader(s, "s", nullptr));
  double m_fine = 0, m_all = 0;
  for (int i = 0; i < 200000; ++i) {
    double r = ds.sample_radius_m(rng);
    m_all += r * r * r;
    if (2 * r < 2e-4) m_fine += r * r * r;
  }
  CHECK(m_fine / m_all == Approx(0.5).epsilon(0.03));
  json bad = {{"kind", "sieve"}, {"diameters_m", {2e-4, 1e-4}}, {"cumulative_mass_fraction", {0.0, 1.0}}};
  CHECK_THROWS_WITH(SizeDistribution::from_config(FieldReader(bad, "particles.size_distribution", nullptr)),
                    Catch::Contains("particles.size_distribution.diameters_m"));
}
