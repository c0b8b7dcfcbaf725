// The LIGGGHTS backend (engine/liggghts/): the deck is written from the config's own fields, what
// LIGGGHTS cannot express is refused naming the field, the cache key carries the backend and the
// LIGGGHTS version, and a small LIGGGHTS repose run read by regocal's operators lands within 2 deg
// of the embedded engine's on the same config (mean of 3 seeds). Needs the Debian package
// `liggghts` (scripts/setup.sh installs it); the tests that run it fail, naming it, without it.
#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include "engine/config/config_reader.hpp"
#include "engine/evaluator/evaluator.hpp"
#include "engine/experiments/experiment.hpp"
#include "engine/experiments/repose_config.hpp"
#include "engine/liggghts/liggghts_deck.hpp"
#include "engine/liggghts/liggghts_evaluator.hpp"
#include "engine/liggghts/liggghts_log.hpp"
#include "engine/liggghts/liggghts_process.hpp"

using namespace regocal;

namespace {

// The shipped quick repose config without its (JKR) surface energy: a run both engines can do.
json quick_dry_config() {
  json c = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/repose_quick.json");
  c["pairs"]["lhs1-lhs1"].erase("surface_energy_J_m2");
  c["output"] = {{"interval_s", 0.5}, {"vtk", false}, {"csv", false}};
  return c;
}

json with_liggghts(json c) {
  c["engine"] = "liggghts";
  return c;
}

std::string field_of_error(const json& config) {
  try {
    canonical_form(config);
  } catch (const ConfigError& e) {
    return e.field();
  }
  return "(accepted)";
}

bool is_prime(std::int64_t n) {
  for (std::int64_t d = 2; d * d <= n; ++d)
    if (n % d == 0) return false;
  return n > 1;
}

}  // namespace

TEST_CASE("liggghts deck: materials, pair laws, count, time step and stages come from the config", "[liggghts]") {
  json config = quick_dry_config();
  const ReposeConfig c = read_repose_config(config, nullptr);
  const LiggghtsDeck deck = write_liggghts_repose_deck(c, "tube.stl", "dump.txt");
  const std::string& in = deck.input;
  // Types 1 lhs1, 2 steel_tube, 3 steel_plate (the config's materials, in that order).
  CHECK(in.find("youngsModulus peratomtype 1000000 200000000000 200000000000") != std::string::npos);
  CHECK(in.find("poissonsRatio peratomtype 0.25 0.29999999999999999 0.29999999999999999") != std::string::npos);
  // Restitution row of the particles: 0.5 with themselves, 0.3 with the tube, 0.5 with the plate.
  CHECK(in.find("coefficientRestitution peratomtypepair 3 &\n    0.5 0.29999999999999999 0.5") != std::string::npos);
  CHECK(in.find("coefficientFriction peratomtypepair 3 &\n    0.5 0 0.5") != std::string::npos);
  CHECK(in.find("coefficientRollingFriction peratomtypepair 3 &\n    0.10000000000000001 0 0.10000000000000001") != std::string::npos);
  // The default rolling model is EPSD (LIGGGHTS epsd, which needs its viscous-damping table); the
  // frictionless tube (mu_r 0) gets no rolling model at all.
  CHECK(in.find("pair_style gran model hertz tangential history rolling_friction epsd\n") != std::string::npos);
  CHECK(in.find("coefficientRollingViscousDamping") != std::string::npos);
  CHECK(in.find("fix plate all wall/gran model hertz tangential history rolling_friction epsd primitive type 3 zplane") != std::string::npos);
  CHECK(in.find("fix tube all wall/gran model hertz tangential history mesh") != std::string::npos);
  std::ostringstream count, dt;
  count << "particles_in_region " << c.setup.particles.count << ' ';
  CHECK(in.find(count.str()) != std::string::npos);
  char step[64];
  std::snprintf(step, sizeof step, "timestep %.17g\n", c.setup.settings.time_step_s);
  CHECK(in.find(step) != std::string::npos);
  CHECK(in.find("move/mesh mesh tube_mesh linear 0.0 0.0 0.01") != std::string::npos);  // lift speed 0.01 m/s
  CHECK(in.find("fix gravity all gravity 9.8") != std::string::npos);
  for (const char* stage : {"REGOCAL begin fill", "REGOCAL end fill", "REGOCAL begin lift", "REGOCAL end lift", "REGOCAL begin rest", "REGOCAL end rest", "REGOCAL final"})
    CHECK(in.find(stage) != std::string::npos);
  CHECK(is_prime(deck.seed));

  // EPSD2 on the particle pairs: the pair style's model follows, and no damping table is needed.
  config["pairs"]["lhs1-lhs1"]["rolling_model"] = "epsd2";
  config["pairs"]["lhs1-steel_plate"]["rolling_model"] = "epsd2";
  const std::string in2 = write_liggghts_repose_deck(read_repose_config(config, nullptr), "t", "d").input;
  CHECK(in2.find("pair_style gran model hertz tangential history rolling_friction epsd2\n") != std::string::npos);
  CHECK(in2.find("coefficientRollingViscousDamping") == std::string::npos);
}

TEST_CASE("liggghts backend: what LIGGGHTS cannot express is refused, naming the field", "[liggghts]") {
  const json base = with_liggghts(quick_dry_config());
  json jkr = base;
  jkr["pairs"]["lhs1-lhs1"]["surface_energy_J_m2"] = 1e-7;  // the shipped quick config's own value
  CHECK(field_of_error(jkr) == "pairs.lhs1-lhs1.surface_energy_J_m2");
  json plate_jkr = base;
  plate_jkr["pairs"]["lhs1-steel_plate"]["surface_energy_J_m2"] = 0.01;
  CHECK(field_of_error(plate_jkr) == "pairs.lhs1-steel_plate.surface_energy_J_m2");
  json dynamic = base;
  dynamic["pairs"]["lhs1-lhs1"]["dynamic_friction"] = 0.4;
  CHECK(field_of_error(dynamic) == "pairs.lhs1-lhs1.dynamic_friction");
  json damped = base;
  damped["pairs"]["lhs1-lhs1"]["rolling_model"] = "epsd2";
  damped["pairs"]["lhs1-lhs1"]["rolling_damping_ratio"] = 0.3;
  CHECK(field_of_error(damped) == "pairs.lhs1-lhs1.rolling_damping_ratio");
  json poly = base;
  poly["particles"]["size_distribution"] = {{"kind", "uniform"}, {"min_radius_m", 7e-4}, {"max_radius_m", 9e-4}};
  CHECK(field_of_error(poly) == "particles.size_distribution.kind");
  json pin = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/pin_on_disc_quick.json");
  pin["engine"] = "liggghts";
  CHECK(field_of_error(pin) == "engine");
  json unknown = quick_dry_config();
  unknown["engine"] = "mercurydpm";
  CHECK(field_of_error(unknown) == "engine");
  json stray = quick_dry_config();
  stray["liggghts"] = {{"ranks", 2}};
  CHECK(field_of_error(stray) == "liggghts");
  json ranks = base;
  ranks["liggghts"] = {{"ranks", 0}};
  CHECK(field_of_error(ranks) == "liggghts.ranks");
  json typo = base;
  typo["liggghts"] = {{"rank", 2}};
  CHECK(field_of_error(typo) == "liggghts.rank");
}

TEST_CASE("liggghts backend: the cache key holds the backend, the rank count and the LIGGGHTS version", "[liggghts]") {
  const json ours = quick_dry_config();
  json explicit_ours = ours;
  explicit_ours["engine"] = "regocal";
  CHECK(canonical_form(explicit_ours) == canonical_form(ours));  // the default names the same run
  CHECK_FALSE(canonical_form(ours).contains("engine"));          // keys of existing runs unchanged

  const json lig = canonical_form(with_liggghts(ours));
  CHECK(lig.at("engine") == "liggghts");
  CHECK(lig.at("liggghts").at("ranks") == 1);
  const std::string version = lig.at("liggghts").at("version");
  CHECK(version.rfind("LIGGGHTS-PUBLIC ", 0) == 0);
  CHECK(version == liggghts_install().version);
  CHECK(lig.at("engine_version") == canonical_form(ours).at("engine_version"));
  json without_backend = lig;
  without_backend.erase("engine");
  without_backend.erase("liggghts");
  CHECK(without_backend == canonical_form(ours));  // the same experiment fields, resolved alike
  json two = with_liggghts(ours);
  two["liggghts"] = {{"ranks", 2}};
  CHECK(canonical_form(two) != lig);
  CHECK(canonical_form(lig) == lig);  // a canonical form read back in is its own canonical form
  // The service's admission check costs a LIGGGHTS run as the same particle-steps.
  CHECK(estimate_run_cost(with_liggghts(ours)).particle_steps() == estimate_run_cost(ours).particle_steps());
  CHECK(estimate_run_cost(lig).particles == estimate_run_cost(ours).particles);
  // A replicate config keys on the backend too.
  json reps = with_liggghts(ours);
  reps["replicates"] = {{"count", 2}};
  CHECK(canonical_run_form(reps).at("liggghts").at("version") == version);
}

TEST_CASE("liggghts tube mesh: 72 flat facets tangent to the inner radius, normals inward", "[liggghts]") {
  const double R = 0.01, H = 0.03;
  const std::string stl = cylinder_shell_stl(R, H, 72, 11);
  std::istringstream in(stl);
  std::string word;
  int facets = 0;
  double max_r = 0, min_z = 1, max_z = -1;
  std::vector<std::array<double, 3>> v;
  std::vector<std::array<double, 3>> normals;
  while (in >> word) {
    if (word == "normal") {
      std::array<double, 3> n{};
      in >> n[0] >> n[1] >> n[2];
      normals.push_back(n);
      ++facets;
    }
    if (word == "vertex") {
      std::array<double, 3> p{};
      in >> p[0] >> p[1] >> p[2];
      v.push_back(p);
      max_r = std::max(max_r, std::hypot(p[0], p[1]));
      min_z = std::min(min_z, p[2]);
      max_z = std::max(max_z, p[2]);
    }
  }
  REQUIRE(facets == 72 * 11 * 2);
  REQUIRE(v.size() == 3u * facets);
  CHECK(min_z == Approx(0.0).margin(1e-15));
  CHECK(max_z == Approx(H).epsilon(1e-12));
  CHECK(max_r * std::cos(M_PI / 72) == Approx(R).epsilon(1e-12));  // the facets' mid-lines touch R
  for (int f = 0; f < facets; ++f) {
    // every facet's plane is at distance R from the axis, and its normal points at the axis
    const auto& a = v[3 * f];
    const auto& n = normals[f];
    const double distance = -(a[0] * n[0] + a[1] * n[1] + a[2] * n[2]);
    CHECK(distance == Approx(R).epsilon(1e-9));
    CHECK(std::hypot(n[0], n[1]) == Approx(1.0).epsilon(1e-12));
  }
}

TEST_CASE("liggghts seeds and output: primes per seed, the log's stages and loop times, the dump", "[liggghts]") {
  std::set<std::int64_t> seeds;
  for (std::uint64_t s = 0; s < 50; ++s) {
    const std::int64_t p = liggghts_seed(s);
    CHECK(p > 10000);
    CHECK(is_prime(p));
    seeds.insert(p);
  }
  CHECK(seeds.size() == 50u);

  LiggghtsLog log;
  for (const char* line : {"REGOCAL begin fill time_s 0 step 0", "REGOCAL inserted 2813",
                           "Loop time of 2.5 on 1 procs for 1000 steps with 2813 atoms",
                           "REGOCAL end fill met 1 time_s 0.19 step 4712 value 1e-11",
                           "REGOCAL column atoms 2469 top_m 0.0297", "REGOCAL begin lift time_s 0.19 step 4712",
                           "Loop time of 1.5 on 2 procs for 500 steps with 2469 atoms",
                           "REGOCAL end lift met 1 time_s 1.47 step 36562 value 0.0016 rim_m 0.0128",
                           "REGOCAL final atoms 2469 time_s 1.52 step 37842 keatom_J 8e-12", "ERROR: Lost atoms: original 5 current 4"}) {
    log.read_line(line);
  }
  CHECK(log.inserted == 2813);
  CHECK(log.column_atoms == 2469);
  CHECK(log.column_top_m == Approx(0.0297));
  REQUIRE(log.stages.size() == 2u);
  CHECK(log.stage("fill")->met);
  CHECK(log.stage("fill")->end_step == 4712);
  CHECK(log.stage("lift")->rim_m == Approx(0.0128));
  CHECK(log.stage("lift")->end_time_s - log.stage("lift")->begin_time_s == Approx(1.28));
  CHECK(log.loop_s == Approx(4.0));
  CHECK(log.particle_steps == Approx(1000.0 * 2813 + 500.0 * 2469));
  CHECK(log.final_step == 37842);
  CHECK(log.errors.size() == 1u);

  const auto dir = std::filesystem::temp_directory_path() / "regocal_liggghts_dump_test";
  std::filesystem::create_directories(dir);
  {
    std::ofstream d(dir / "dump.txt");
    d << "ITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
      << "ITEM: ATOMS id x y z radius vx vy vz\n1 1e-3 2e-3 3e-3 8e-4 0 0 0\n2 -1e-3 0 8e-4 8e-4 0 3 4\n";
  }
  const LiggghtsDump dump = read_liggghts_dump((dir / "dump.txt").string());
  REQUIRE(dump.heap.size() == 2u);
  CHECK(dump.heap.z_m[0] == Approx(3e-3));
  CHECK(dump.max_speed_m_s == Approx(5.0));
  CHECK(dump.finite);
  {
    std::ofstream d(dir / "nan.txt");
    d << "ITEM: ATOMS id x y z radius vx vy vz\n1 nan 0 0 8e-4 0 0 0\n";
  }
  CHECK_THROWS_AS(read_liggghts_dump((dir / "nan.txt").string()), SimulationError);
  CHECK_THROWS_WITH(read_liggghts_dump((dir / "missing.txt").string()), Catch::Contains("missing.txt"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("liggghts backend: a LIGGGHTS repose read by our operators is within 2 deg of the embedded engine's (mean of 3 seeds)", "[liggghts][slow]") {
  // The quick fidelity (d 1.6 mm, ~2,800 grains in the lab's 20 x 30 mm tube), dry, lifted at
  // 0.02 m/s (inside the lab's 0.008-0.1 m/s) rather than 0.01 to halve the lift's steps for CI's
  // time. One heap's h/r scatters ~1.2 deg between seeds (docs/repose.md), so a mean of 3 has ~0.7 deg
  // and the difference of two such means ~1 deg: 2 deg is two standard errors, and a real difference
  // in the physics (a rolling model or a restitution mapped wrongly moves h/r by several degrees,
  // docs/repose.md) fails it. Measured (20 Dec 2026, seeds 1-3): h/r LIGGGHTS 3.8 12.77 (13.75, 12.28,
  // 12.27), ours 12.50 (11.08, 12.90, 13.53) deg; packing 0.563 / 0.561. At 0.01 m/s (docs/scale_out.md):
  // 20.59 against 21.32.
  json config = quick_dry_config();
  config["lift"]["speed_m_s"] = 0.02;
  config["replicates"] = {{"count", 3}};
  EngineEvaluator evaluator;  // hands the liggghts config to LiggghtsEvaluator, as the product does
  RunContext ctx;             // all cores: the 3 seeds of each engine run side by side
  const json ours = evaluator.evaluate(config, ctx).result;
  const json theirs = evaluator.evaluate(with_liggghts(config), ctx).result;
  const double h_ours = ours.at("angles_deg").at("h_over_r"), h_theirs = theirs.at("angles_deg").at("h_over_r");
  const double cone_ours = ours.at("angles_deg").at("surface_cone"), cone_theirs = theirs.at("angles_deg").at("surface_cone");
  INFO("h/r ours " << h_ours << " LIGGGHTS " << h_theirs << "; cone ours " << cone_ours << " LIGGGHTS " << cone_theirs);
  CHECK(std::abs(h_ours - h_theirs) < 2.0);
  CHECK(theirs.at("valid") == true);
  // The same column: the count comes from the same geometry, and the poured packing agrees.
  CHECK(theirs.at("particles_inserted") == ours.at("particles_inserted"));
  CHECK(theirs.at("column_packing_fraction").get<double>() == Approx(ours.at("column_packing_fraction").get<double>()).margin(0.01));
  const json& per_seed = theirs.at("replicates").at("per_seed");
  CHECK(per_seed.at("liggghts.particle_steps_per_s").size() == 3u);
  CHECK(theirs.at("liggghts").at("particle_steps_per_s").get<double>() > 1e5);
  CHECK(theirs.at("engine") == "liggghts");
}

TEST_CASE("liggghts backend: a cancelled run stops LIGGGHTS and says so", "[liggghts]") {
  std::atomic<bool> cancel{false};
  RunContext ctx;
  ctx.threads = 1;
  ctx.cancel = &cancel;
  std::thread stopper([&cancel] {
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    cancel = true;
  });
  // The run takes ~40 s; the cancel comes after 1.5 s, while LIGGGHTS runs, and only the backend's
  // cancel path says "LIGGGHTS stopped".
  CHECK_THROWS_WITH(EngineEvaluator().evaluate(with_liggghts(quick_dry_config()), ctx), Catch::Contains("cancelled (LIGGGHTS stopped)"));
  stopper.join();
}

TEST_CASE("liggghts backend: a launch that failed in Open MPI's start-up is recognised, a run that failed later is not", "[liggghts]") {
  // The output of the one launch CI saw fail (22 Dec 2026), abridged: nothing of the deck came.
  const std::vector<std::string> startup = {
      "  ompi_mpi_init: ompi_rte_init failed",
      "  --> Returned \"Unable to start a daemon on the local node\" (-127) instead of \"Success\" (0)",
      "*** An error occurred in MPI_Init",
      "*** on a NULL communicator"};
  LiggghtsLog nothing;
  CHECK(liggghts_mpi_startup_failed(1, startup, nothing));
  CHECK_FALSE(liggghts_mpi_startup_failed(0, startup, nothing));  // exit 0 is not a failure
  // The deck had begun (its insertion line or a stage came): the run computed something, not retried.
  LiggghtsLog begun;
  begun.read_line("REGOCAL inserted 2813");
  CHECK(begun.inserted == 2813);
  CHECK_FALSE(liggghts_mpi_startup_failed(1, startup, begun));
  // A LIGGGHTS error of the deck itself (no MPI start-up text): not retried.
  CHECK_FALSE(liggghts_mpi_startup_failed(1, {"ERROR: Illegal fix wall/gran command (../fix_wall_gran.cpp:123)"}, nothing));
}
