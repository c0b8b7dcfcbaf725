// Angle-of-repose read-out on synthetic heaps with a known surface (engine/readout/).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "engine/config/config_reader.hpp"
#include "engine/readout/repose_angle.hpp"
#include "engine/readout/synthetic_heap.hpp"

using namespace regocal;

namespace {

struct Angles {
  double v[5];
};
const char* kNames[5] = {"h_over_r", "bottom", "top", "side_left", "side_right"};

Angles angles_of(const ReposeReadout& r) {
  return {{r.h_over_r_deg, r.bottom_deg, r.top_deg, r.side_left_deg, r.side_right_deg}};
}

// Reads `seeds` cones; checks each heap against `single_tol` (sector operators) / `side_tol`
// (side cuts) and the mean over heaps against `mean_tol` (bias).
void check_cones(double angle_deg, double base_radius_m, double particle_radius_m, int seeds, double mean_tol,
                 double single_tol, double side_tol) {
  double mean[5] = {0, 0, 0, 0, 0};
  for (int seed = 1; seed <= seeds; ++seed) {
    auto heap = make_synthetic_cone(angle_deg, base_radius_m, particle_radius_m, static_cast<unsigned>(seed));
    auto r = read_repose_angles(heap, {});
    INFO("angle " << angle_deg << " deg, particle radius " << particle_radius_m << " m, seed " << seed << ": "
                  << to_json(r)["angles_deg"].dump());
    CHECK(r.valid);
    Angles a = angles_of(r);
    for (int k = 0; k < 5; ++k) {
      INFO(kNames[k]);
      CHECK(std::abs(a.v[k] - angle_deg) < (k < 3 ? single_tol : side_tol));
      mean[k] += a.v[k] / seeds;
    }
  }
  for (int k = 0; k < 5; ++k) {
    INFO("mean over " << seeds << " heaps of " << kNames[k] << " = " << mean[k] << " deg, cone " << angle_deg);
    CHECK(std::abs(mean[k] - angle_deg) < mean_tol);
  }
}

}  // namespace

// The read-out error on a synthetic cone is statistical: every operator is a regression through
// rough grain tops, so it falls with the number of grains behind each fit (and with the roughness
// relative to the heap), not with a tuning of the operator. Measured over 40 heaps per angle
// (docs/readout_accuracy.md, bench: same calls, seeds 1-40):
//  - R = 20 mm, a = 0.35 mm (57 grain radii across the base radius, 6,000-14,000 grains): every
//    operator within 0.43 deg on every heap (worst: top at 25 deg), means within 0.03 deg;
//  - R = 20 mm, a = 0.5 mm (40 radii, 1,900-4,700 grains, standard fidelity's resolution): means
//    within 0.09 deg, sd 0.08-0.35 deg, single heaps up to 0.87 deg (side cut at 25 deg).
// Roughness: one grain radius (every column top lowered by U[0, a]).
TEST_CASE("readout: 25 deg cone, 0.35 mm grains, every operator within 0.5 deg on every heap", "[readout]") {
  check_cones(25.0, 20e-3, 0.35e-3, 8, 0.15, 0.5, 0.5);
}
TEST_CASE("readout: 35 deg cone, 0.35 mm grains, every operator within 0.5 deg on every heap", "[readout]") {
  check_cones(35.0, 20e-3, 0.35e-3, 8, 0.15, 0.5, 0.5);
}
TEST_CASE("readout: 45 deg cone, 0.35 mm grains, every operator within 0.5 deg on every heap", "[readout]") {
  check_cones(45.0, 20e-3, 0.35e-3, 8, 0.15, 0.5, 0.5);
}
TEST_CASE("readout: 25, 35 and 45 deg cones, 0.5 mm grains, operators unbiased to 0.15 deg", "[readout]") {
  for (double angle : {25.0, 35.0, 45.0}) check_cones(angle, 20e-3, 0.5e-3, 8, 0.15, 1.0, 1.0);
}

// R = 20 mm, a = 1 mm: only 10 grain diameters across the base radius (180-550 grains), 7-10
// grains tall at 35-45 deg. Bias stays below 1 deg; a single heap scatters by up to ~2 deg (sector
// operators) and ~4 deg (side cuts). At 25 deg the heap is under 5 grains tall and the bottom band
// holds 1-2 bins: not tested, see the report.
TEST_CASE("readout: 35 and 45 deg cones, 1 mm grains, operators unbiased to 1 deg", "[readout]") {
  check_cones(35.0, 20e-3, 1e-3, 8, 1.0, 2.5, 5.0);
  check_cones(45.0, 20e-3, 1e-3, 8, 1.0, 2.5, 5.0);
}

TEST_CASE("readout: a two-slope heap reads its lower slope as bottom and its upper slope as top", "[readout]") {
  // Fig. 4.27-like: 41.1 deg over the lower part, 31.3 deg near the apex; kink at 8 mm height.
  const double kPi = 3.14159265358979323846;
  const double t_bot = std::tan(41.1 * kPi / 180), t_top = std::tan(31.3 * kPi / 180);
  const double R = 20e-3, kink_h = 8e-3, kink_r = R - kink_h / t_bot, apex_h = kink_h + kink_r * t_top;
  auto heap = make_synthetic_heap({0.0, kink_r, R}, {apex_h, kink_h, 0.0}, 0.25e-3, 3);
  ReposeReadoutOptions o;
  // Bands inside each straight part: the kink is at 8 / 13.1 = 61 % of the height.
  o.bottom_band_high = 0.5;
  o.top_band_low = 0.7;
  auto r = read_repose_angles(heap, o);
  INFO(to_json(r)["angles_deg"].dump());
  CHECK(r.valid);
  CHECK(r.bottom_deg == Approx(41.1).margin(0.75));
  CHECK(r.top_deg == Approx(31.3).margin(0.75));
  CHECK(r.side_left_deg == Approx(41.1).margin(1.5));
  CHECK(r.side_right_deg == Approx(41.1).margin(1.5));
  // The chord from apex to foot lies between the two slopes, as the lab's h/r below its bottom angle.
  CHECK(r.h_over_r_deg > 31.3 + 1.0);
  CHECK(r.h_over_r_deg < 41.1 - 1.0);
}

TEST_CASE("readout: a flat layer reads below 3 deg and is flagged, never NaN", "[readout]") {
  for (int layers : {1, 3}) {
    auto bed = make_synthetic_flat_layer(20e-3, 0.5e-3, layers, 7);
    auto r = read_repose_angles(bed, {});
    INFO(layers << " layers: " << to_json(r)["angles_deg"].dump() << " reason " << r.reason);
    CHECK_FALSE(r.valid);
    CHECK(std::string(r.reason).find("flat") != std::string::npos);
    for (double a : angles_of(r).v) {
      CHECK(std::isfinite(a));
      CHECK(std::abs(a) < 3.0);
    }
  }
}

TEST_CASE("readout: a cone on a base layer reads the same angle", "[readout]") {
  SyntheticHeapOptions so;
  so.base_layer_radius_m = 30e-3;
  auto heap = make_synthetic_cone(35.0, 20e-3, 0.5e-3, 4, so);
  auto r = read_repose_angles(heap, {});
  INFO(to_json(r)["angles_deg"].dump());
  CHECK(r.valid);
  CHECK(r.base_level_m == Approx(1e-3).margin(1e-6));  // top of the one-grain layer
  for (int k = 0; k < 3; ++k) CHECK(std::abs(angles_of(r).v[k] - 35.0) < 0.75);
}

TEST_CASE("readout: an off-axis cone reads right with the centroid axis, wrong without", "[readout]") {
  SyntheticHeapOptions so;
  so.axis_x_m = 4e-3;
  so.axis_y_m = -3e-3;
  so.plate_z_m = 0.1;
  auto heap = make_synthetic_cone(35.0, 20e-3, 0.5e-3, 5, so);
  ReposeReadoutOptions o;
  o.plate_z_m = 0.1;
  auto wrong = read_repose_angles(heap, o);  // axis at (0, 0): 5 mm off
  o.axis_from_centroid = true;
  auto r = read_repose_angles(heap, o);
  INFO(to_json(r)["angles_deg"].dump() << " vs given axis " << to_json(wrong)["angles_deg"].dump());
  CHECK(r.axis_x_m == Approx(4e-3).margin(0.2e-3));
  CHECK(r.axis_y_m == Approx(-3e-3).margin(0.2e-3));
  for (int k = 0; k < 5; ++k) CHECK(std::abs(angles_of(r).v[k] - 35.0) < (k < 3 ? 0.75 : 2.0));
  // Off-axis sectors see a smeared profile: the apex reads low, so h/r reads low.
  CHECK(wrong.h_over_r_deg < r.h_over_r_deg - 1.0);
}

TEST_CASE("readout: the same heap gives bitwise the same read-out", "[readout]") {
  auto a = make_synthetic_cone(35.0, 20e-3, 0.5e-3, 11);
  auto b = make_synthetic_cone(35.0, 20e-3, 0.5e-3, 11);
  REQUIRE(a.x_m == b.x_m);
  REQUIRE(a.z_m == b.z_m);
  auto ra = read_repose_angles(a, {}), rb = read_repose_angles(b, {});
  double va[5], vb[5];
  std::memcpy(va, angles_of(ra).v, sizeof va);
  std::memcpy(vb, angles_of(rb).v, sizeof vb);
  CHECK(std::memcmp(va, vb, sizeof va) == 0);
  CHECK(to_json(ra).dump() == to_json(rb).dump());
  // A different seed is a different heap.
  CHECK(make_synthetic_cone(35.0, 20e-3, 0.5e-3, 12).x_m != a.x_m);
}

TEST_CASE("readout: the seed's highest-particle envelope is available and close", "[readout]") {
  auto heap = make_synthetic_cone(35.0, 20e-3, 0.5e-3, 2);
  ReposeReadoutOptions o;
  o.envelope = ReposeEnvelope::kHighest;
  auto r = read_repose_angles(heap, o);
  INFO(to_json(r)["angles_deg"].dump());
  CHECK(r.valid);
  for (int k = 0; k < 3; ++k) CHECK(std::abs(angles_of(r).v[k] - 35.0) < 1.0);
}

TEST_CASE("readout: to_json carries every operator with units in the names", "[readout]") {
  auto r = read_repose_angles(make_synthetic_cone(30.0, 20e-3, 0.5e-3, 1), {});
  json j = to_json(r);
  for (const char* k : {"h_over_r", "bottom", "top", "side_left", "side_right"}) REQUIRE(j["angles_deg"].contains(k));
  CHECK(j["angles_deg"]["bottom"].get<double>() == r.bottom_deg);
  CHECK(j["heap_height_m"].get<double>() == Approx(std::tan(30.0 * 3.14159265358979 / 180) * 20e-3).margin(1.0e-3));
  CHECK(j["sector_angles_deg"]["bottom"].size() == 20);
  CHECK(j["sector_base_radius_m"].size() == 20);
  CHECK(j["profile"]["radius_m"].size() == r.profile_radius_m.size());
  CHECK(j["fits"]["bottom"]["points"].get<int>() >= 2);
  // A 30 deg cone of 0.5 mm grains is 11.5 diameters tall: bands by radius above a 1.5 d toe.
  CHECK(j["bands_by_radius"].get<bool>());
  CHECK(j["toe_m"].get<double>() == Approx(1.5e-3).epsilon(0.02));
  // A 35 deg cone of 1 mm grains is 7 diameters tall: bands by height above a one-diameter toe.
  json short_heap = to_json(read_repose_angles(make_synthetic_cone(35.0, 20e-3, 1e-3, 1), {}));
  CHECK_FALSE(short_heap["bands_by_radius"].get<bool>());
  CHECK(short_heap["toe_m"].get<double>() == Approx(2e-3).epsilon(0.02));
}

TEST_CASE("readout: bad particles and options are refused naming the field", "[readout]") {
  HeapParticles p = make_synthetic_cone(35.0, 10e-3, 0.5e-3, 1);
  p.radius_m.pop_back();
  CHECK_THROWS_WITH(read_repose_angles(p, {}), Catch::Contains("radius_m"));
  HeapParticles q = make_synthetic_cone(35.0, 10e-3, 0.5e-3, 1);
  q.z_m[3] = std::nan("");
  CHECK_THROWS_WITH(read_repose_angles(q, {}), Catch::Contains("particles[3]"));
  ReposeReadoutOptions o;
  o.sectors = 0;
  CHECK_THROWS_WITH(read_repose_angles(make_synthetic_cone(35.0, 10e-3, 0.5e-3, 1), o), Catch::Contains("sectors"));
  o = {};
  o.top_band_low = 0.95;
  CHECK_THROWS_AS(read_repose_angles(make_synthetic_cone(35.0, 10e-3, 0.5e-3, 1), o), ConfigError);

  json cfg = {{"sectors", 24}, {"axis", "centroid"}, {"bin_width_m", 1e-3}};
  auto ro = read_repose_readout_options(FieldReader(cfg, "readout", nullptr));
  CHECK(ro.sectors == 24);
  CHECK(ro.axis_from_centroid);
  CHECK(ro.bin_width_m == 1e-3);
  json bad = {{"sectors", 500}};
  CHECK_THROWS_WITH(read_repose_readout_options(FieldReader(bad, "readout", nullptr)), Catch::Contains("readout.sectors"));
  json typo = {{"sector", 20}};
  CHECK_THROWS_AS(read_repose_readout_options(FieldReader(typo, "readout", nullptr)), ConfigError);
}

TEST_CASE("readout: too few particles give valid = false with a reason, finite angles", "[readout]") {
  HeapParticles few{{0.0, 1e-3, -1e-3}, {0.0, 0.0, 0.0}, {0.5e-3, 0.5e-3, 0.5e-3}, {0.5e-3, 0.5e-3, 0.5e-3}};
  auto r = read_repose_angles(few, {});
  CHECK_FALSE(r.valid);
  CHECK(r.reason.find("too few particles") != std::string::npos);
  for (double a : angles_of(r).v) CHECK(std::isfinite(a));
  auto none = read_repose_angles(HeapParticles{}, {});
  CHECK_FALSE(none.valid);
  CHECK(none.reason == "no particles");
}

// Benchmark (not run by CTest): per operator, the largest |error| over seeds 1-8 and 1-N, the mean
// error and its sd, on cones of 25/35/45 deg of grains of radius REGOCAL_BENCH_RADIUS_M (default
// 0.5 mm), R = 20 mm, N = REGOCAL_BENCH_SEEDS (default 40). bench/readout_accuracy.sh prints the
// tables of docs/readout_accuracy.md.
TEST_CASE("benchmark: read-out error on synthetic cones", "[.bench][readout_accuracy]") {
  const char* s = std::getenv("REGOCAL_BENCH_SEEDS");
  const char* a = std::getenv("REGOCAL_BENCH_RADIUS_M");
  const int seeds = s ? std::max(1, std::atoi(s)) : 40;
  const double radius_m = a ? std::atof(a) : 0.5e-3;
  for (double angle : {25.0, 35.0, 45.0}) {
    double max8[5] = {0, 0, 0, 0, 0}, max_all[5] = {0, 0, 0, 0, 0}, sum[5] = {0, 0, 0, 0, 0}, sum2[5] = {0, 0, 0, 0, 0};
    int invalid = 0;
    size_t grains = 0;
    for (int seed = 1; seed <= seeds; ++seed) {
      auto heap = make_synthetic_cone(angle, 20e-3, radius_m, static_cast<unsigned>(seed));
      grains += heap.size();
      auto r = read_repose_angles(heap, {});
      invalid += r.valid ? 0 : 1;
      Angles v = angles_of(r);
      for (int k = 0; k < 5; ++k) {
        const double e = v.v[k] - angle;
        if (seed <= 8) max8[k] = std::max(max8[k], std::abs(e));
        max_all[k] = std::max(max_all[k], std::abs(e));
        sum[k] += e;
        sum2[k] += e * e;
      }
    }
    std::printf("| cone %.0f deg, a %.2f mm, %zu grains (mean), %d of %d invalid | max8 | max%d | mean | sd |\n", angle,
                radius_m * 1e3, grains / static_cast<size_t>(seeds), invalid, seeds, seeds);
    for (int k = 0; k < 5; ++k) {
      const double m = sum[k] / seeds, sd = std::sqrt(std::max(0.0, sum2[k] / seeds - m * m));
      std::printf("| %s | %.2f | %.2f | %+.3f | %.2f |\n", kNames[k], max8[k], max_all[k], m, sd);
      CHECK(std::isfinite(m));  // the benchmark measures; the read-out promises no NaN
    }
  }
}

// The whole-surface cone (every exposed grain of the flank between 20 % and 80 % of the height)
// rests on hundreds of grains, so it must read every single synthetic cone within 0.3 deg, at the
// standard fidelity's resolution (0.5 mm grains, 40 radii across) as well as at 57 radii.
TEST_CASE("readout: the whole-surface cone reads every synthetic cone within 0.3 deg", "[readout]") {
  for (double grain_radius_m : {0.35e-3, 0.5e-3}) {
    for (double angle : {25.0, 35.0, 45.0}) {
      double mean = 0;
      for (unsigned seed = 1; seed <= 8; ++seed) {
        auto r = read_repose_angles(make_synthetic_cone(angle, 20e-3, grain_radius_m, seed), {});
        INFO("cone " << angle << " deg, grain radius " << grain_radius_m << " m, seed " << seed << ": surface cone "
                     << r.surface_cone_deg << " deg over " << r.surface_cone_line.points << " grains");
        CHECK(r.valid);
        CHECK(r.surface_cone_line.points > 200);
        CHECK(std::abs(r.surface_cone_deg - angle) < 0.3);
        mean += r.surface_cone_deg / 8;
      }
      INFO("mean of 8 heaps " << mean << " deg against " << angle);
      CHECK(std::abs(mean - angle) < 0.1);
    }
  }
}

TEST_CASE("readout: the whole-surface cone reads a two-slope heap between its slopes, closer to the wider flank", "[readout]") {
  // 41.1 deg below a kink at 8 mm, 31.3 deg above it (as the two-slope test above): the band
  // 20-80 % of 13.1 mm spans both parts, the lower one over the larger radial range.
  const double kPi = 3.14159265358979323846;
  const double t_bot = std::tan(41.1 * kPi / 180), t_top = std::tan(31.3 * kPi / 180);
  const double R = 20e-3, kink_h = 8e-3, kink_r = R - kink_h / t_bot, apex_h = kink_h + kink_r * t_top;
  auto r = read_repose_angles(make_synthetic_heap({0.0, kink_r, R}, {apex_h, kink_h, 0.0}, 0.25e-3, 3), {});
  INFO(to_json(r)["angles_deg"].dump());
  CHECK(r.surface_cone_deg > 31.3 + 1.0);
  CHECK(r.surface_cone_deg < 41.1 - 1.0);
}

TEST_CASE("readout: cone band options are checked and named", "[readout]") {
  ReposeReadoutOptions o;
  o.cone_band_low = 0.8;
  o.cone_band_high = 0.2;
  auto heap = make_synthetic_cone(35.0, 20e-3, 0.5e-3, 1);
  try {
    read_repose_angles(heap, o);
    FAIL("no error");
  } catch (const ConfigError& e) {
    CHECK(std::string(e.what()).find("cone_band_high") != std::string::npos);
  }
}
