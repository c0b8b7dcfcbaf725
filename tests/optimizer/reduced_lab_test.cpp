#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>

#include "engine/config/config_reader.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/diagnosis/twin.hpp"

using namespace regocal;

// The reduced lab model's two coefficient sets (optimizer/diagnosis/reduced_lab.hpp): the stylised
// one written by hand, and the engine one fitted to the DEM's own heaps by
// bench/reduced_lab_signatures.sh (its cells and fit are in bench/data/reduced_lab_signatures.json).

namespace {

json repose_config(const std::string& set, double mu_s, double mu_r, double gamma_J_m2, double width) {
  const double r = 3.75e-5;
  json c = {{"experiment", "reduced_repose"},
            {"seed", 1},
            {"pairs", {{"regolith-regolith", {{"sliding_friction", mu_s}, {"rolling_friction", mu_r}, {"surface_energy_J_m2", gamma_J_m2}}}}},
            {"particles", {{"size_distribution", {{"kind", "uniform"}, {"min_radius_m", r * (1 - width)}, {"max_radius_m", r * (1 + width)}}}}}};
  if (!set.empty()) c["coefficients"] = set;
  return c;
}

json signatures() {
  std::ifstream in(std::string(REGOCAL_SOURCE_DIR) + "/bench/data/reduced_lab_signatures.json");
  REQUIRE(in.good());
  return json::parse(in);
}

const ReducedReadout& readout(const ReducedReposeCoefficients& k, const std::string& name) {
  if (name == "h_over_r") return k.h_over_r;
  if (name == "bottom") return k.bottom;
  if (name == "top") return k.top;
  return k.packing;
}

}  // namespace

TEST_CASE("the stylised reduced repose model is the documented formula and the default set", "[diagnosis][reduced]") {
  const double mu_s = 0.45, mu_r = 0.15, gamma = 4e-5, width = 0.2;
  const double phi = 41.22 / (1 + std::exp(-6.11 * (mu_s - 0.12))) + 1.88;
  const double rr = 1 - std::exp(-mu_r / 0.2), e = 1e3 * gamma - 1e-4, c = 272.61 * e;
  for (const std::string set : {"", "stylised"}) {
    json r = reduced_lab_result(repose_config(set, mu_s, mu_r, gamma, width), false);
    CHECK(r["angles_deg"]["bottom"].get<double>() == Approx(phi + 12 * rr + c - 2 * width).epsilon(1e-12));
    CHECK(r["angles_deg"]["h_over_r"].get<double>() == Approx(phi - 6 + 8 * rr + 0.8 * c + 2 * width).epsilon(1e-12));
    CHECK(r["angles_deg"]["top"].get<double>() == Approx(phi - 10 + 4 * rr + 1.4 * c + 5 * width).epsilon(1e-12));
    CHECK(r["column_packing_fraction"].get<double>() == Approx(0.66 - 0.06 * mu_s - 0.05 * rr - 0.4 * e + 0.1 * width).epsilon(1e-12));
    CHECK(r["coefficients"] == "stylised");
  }
}

TEST_CASE("an unknown reduced-model coefficient set is refused by name", "[diagnosis][reduced]") {
  try {
    reduced_lab_result(repose_config("fancy", 0.45, 0, 1e-7, 0), false);
    FAIL("no error");
  } catch (const ConfigError& e) {
    CHECK(std::string(e.what()).find("coefficients") != std::string::npos);
    CHECK(std::string(e.what()).find("'stylised' and 'engine'") != std::string::npos);
  }
}

TEST_CASE("a twin matrix on an unknown coefficient set fails before its first case", "[diagnosis][reduced]") {
  TwinOptions o;
  o.coefficients = "fancy";
  int cases = 0;
  o.progress = [&](const TwinCase&, int, int) { ++cases; };
  CHECK_THROWS_AS(run_twin_matrix(o), ConfigError);
  CHECK(cases == 0);
}

TEST_CASE("the engine coefficients are the ones the signature fit wrote", "[diagnosis][reduced]") {
  // A rerun of `bench/reduced_lab_signatures.sh fit` that is not copied into reduced_lab.cpp fails here.
  const json s = signatures();
  const ReducedReposeCoefficients& k = reduced_repose_coefficients("engine");
  CHECK(k.rolling_saturation == Approx(s["rolling_saturation"].get<double>()).epsilon(1e-3));
  CHECK(k.cohesion_exponent == Approx(s["cohesion_exponent"].get<double>()).epsilon(1e-3));
  CHECK(k.width_exponent == Approx(s["width_exponent"].get<double>()).epsilon(1e-3));
  for (const std::string name : {"h_over_r", "bottom", "top", "packing"}) {
    INFO(name);
    const json& f = s["coefficients"][name];
    const ReducedReadout& r = readout(k, name);
    CHECK(r.offset == Approx(f["offset"].get<double>()).epsilon(1e-3));
    CHECK(r.friction_scale == Approx(f["friction_scale"].get<double>()).epsilon(1e-3).margin(1e-9));
    CHECK(r.friction_linear == Approx(f["friction_linear"].get<double>()).epsilon(1e-3).margin(1e-9));
    CHECK(r.rolling == Approx(f["rolling"].get<double>()).epsilon(1e-3));
    CHECK(r.cohesion == Approx(f["cohesion"].get<double>()).epsilon(1e-3));
    CHECK(r.width == Approx(f["width"].get<double>()).epsilon(1e-3));
    CHECK(r.seed_sd == Approx(s["pooled_seed_sd"][name].get<double>()).epsilon(1e-3));
  }
}

TEST_CASE("the engine coefficients reproduce the DEM heaps they were fitted to", "[diagnosis][reduced]") {
  // Every cell of the signature sweep (quick fidelity, 6 common seeds, one change from the base
  // each): the noise-free engine set against the cell's seed mean, within 3 standard errors of that
  // mean or a floor (the fit has fewer coefficients than cells, so a wrong form shows here).
  const json s = signatures();
  for (const auto& cell : s["cells"]) {
    json r = reduced_lab_result(repose_config("engine", cell["sliding_friction"], cell["rolling_friction"],
                                              cell["surface_energy_lab_J_m2"], cell["relative_width"]),
                                false);
    const double n = cell["seeds"].get<double>();
    for (const std::string name : {"h_over_r", "bottom", "top", "packing"}) {
      INFO(cell["name"].get<std::string>() << " " << name);
      const double model = name == "packing" ? r["column_packing_fraction"].get<double>() : r["angles_deg"][name].get<double>();
      const double se = cell["sd"][name].get<double>() / std::sqrt(n);
      const double floor = name == "packing" ? 0.002 : 0.5;
      CHECK(std::abs(model - cell["mean"][name].get<double>()) <= std::max(3 * se, floor));
    }
  }
}
