// Whole-system properties: energy conservation, neighbour list exactness, rest, determinism, safety.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include "engine/evaluator/evaluator.hpp"
#include "engine/experiments/experiment.hpp"
#include "engine/particles/insertion.hpp"
#include "engine/walls/mesh_builders.hpp"
#include "tests/engine/test_systems.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {
const double E = 1e7, nu = 0.3, rho = 2500;

void add_box(System& s, Vec3 L, int material) {
  const Vec3 normals[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  const Vec3 points[6] = {{0, 0, 0}, {L.x, 0, 0}, {0, 0, 0}, {0, L.y, 0}, {0, 0, 0}, {0, 0, L.z}};
  for (int k = 0; k < 6; ++k) {
    PlaneWall w;
    w.material = material;
    w.point_m = points[k];
    w.normal = normals[k];
    s.add_plane(w);
  }
}
}  // namespace

TEST_CASE("e = 1, mu = 0: total energy of 500 spheres in a closed box drifts less than 1e-4 over 1e5 steps", "[system][energy]") {
  const double r = 5e-4;
  PairProps pp;
  pp.restitution = 1.0;
  pp.friction = 0.0;
  System s(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.1));
  const Vec3 L{0.012, 0.012, 0.012};
  insert_particles(s.particles(), InsertionRegion::box({0, 0, 0}, L), 500, SizeDistribution::monodisperse(r), 0, rho, 7, "n");
  std::mt19937_64 rng(3);
  std::normal_distribution<double> nd(0.0, 0.05);
  for (auto& v : s.particles().velocity_m_s) v = {nd(rng), nd(rng), nd(rng)};
  add_box(s, L, 1);
  s.step();
  const double e0 = s.energy().total_J();
  double max_dev = 0;
  std::size_t max_contacts = 0;
  for (int k = 0; k < 100000; ++k) {
    s.step();
    if (k % 1000 == 0) max_dev = std::max(max_dev, std::abs(s.energy().total_J() - e0) / e0);
    max_contacts = std::max(max_contacts, s.stats().contacts);
  }
  max_dev = std::max(max_dev, std::abs(s.energy().total_J() - e0) / e0);
  CHECK(max_contacts > 0);  // the spheres did collide
  CHECK(max_dev < 1e-4);
}

TEST_CASE("neighbour list gives exactly the brute-force contact set on three random dense configurations", "[system][neighbor]") {
  for (unsigned seed : {1u, 2u, 3u}) {
    Particles p;
    SizeDistribution sizes = SizeDistribution::monodisperse(1e-3);
    if (seed == 2) {
      json d = {{"kind", "uniform"}, {"min_radius_m", 3e-4}, {"max_radius_m", 1.2e-3}};
      sizes = SizeDistribution::from_config(FieldReader(d, "size_distribution", nullptr));
    }
    insert_particles(p, InsertionRegion::box({0, 0, 0}, {0.02, 0.02, 0.02}), 500, sizes, 0, rho, seed, "n");
    // Squeeze positions so many spheres overlap (dense, touching configurations).
    for (auto& x : p.position_m) x *= 0.8;
    const double extra = 2e-4;
    auto reference = brute_force_pairs(p, extra);
    std::set<std::pair<std::uint32_t, std::uint32_t>> ref;
    for (auto [i, j] : reference) ref.insert({std::min(p.id[i], p.id[j]), std::max(p.id[i], p.id[j])});
    NeighborList list;
    list.rebuild(p, nullptr, extra, 2);
    std::set<std::pair<std::uint32_t, std::uint32_t>> got;
    const PairList& pl = list.pairs();
    for (std::size_t i = 0; i < p.size(); ++i)
      for (std::uint32_t k = pl.row_start[i]; k < pl.row_start[i + 1]; ++k) {
        const std::uint32_t a = p.id[i], b = p.id[pl.partner[k]];
        got.insert({std::min(a, b), std::max(a, b)});
      }
    INFO("seed " << seed);
    CHECK(got.size() == pl.size());  // no pair listed twice
    CHECK(got == ref);
    CHECK(ref.size() > 500);
  }
}

namespace {
// A settled, frictional packing in a box.
System settled_box(int threads, unsigned seed, double settle_s, double rolling = 0.1, double rolling_damping = 0.0) {
  const double r = 5e-4;
  PairProps pp;
  pp.restitution = 0.3;
  pp.friction = 0.5;
  pp.rolling = rolling;
  pp.rolling_damping = rolling_damping;
  SystemSettings st = settings_for(r, E, nu, rho, 0.2, {0, 0, -9.81});
  st.threads = threads;
  System s(one_material_table(E, nu, rho, pp), st);
  const Vec3 L{0.01, 0.01, 0.03};
  insert_particles(s.particles(), InsertionRegion::box({0, 0, 0}, L), 400, SizeDistribution::monodisperse(r), 0, rho, seed, "n");
  add_box(s, L, 1);
  s.run(static_cast<long>(settle_s / st.time_step_s));
  return s;
}
}  // namespace

TEST_CASE("a settled packing stays at rest: no creep from the contact history", "[system][rest]") {
  // EPSD rolling with its viscous part: without it the rolling springs of a packing ring on
  // (epsd2 in LIGGGHTS); with it the packing comes to rest.
  System s = settled_box(1, 5, 0.8, 0.1, 0.3);
  REQUIRE(kinetic_energy_J(s.particles()) / s.particles().size() < 1e-11);
  std::vector<std::pair<std::uint32_t, Vec3>> before;
  for (std::size_t i = 0; i < s.particles().size(); ++i) before.push_back({s.particles().id[i], s.particles().position_m[i]});
  s.run(static_cast<long>(0.3 / s.settings().time_step_s));
  double max_move = 0;
  for (std::size_t i = 0; i < s.particles().size(); ++i) {
    const auto it = std::find_if(before.begin(), before.end(), [&](auto& b) { return b.first == s.particles().id[i]; });
    max_move = std::max(max_move, norm(s.particles().position_m[i] - it->second));
  }
  // Less than 0.1% of a radius in 0.3 s (creep would show as steady drift of the heap).
  CHECK(max_move < 5e-7);
  CHECK(kinetic_energy_J(s.particles()) / s.particles().size() < 1e-11);
}

TEST_CASE("a packing in a six-walled box holds histories only for its contacts: half the bytes of a dense layout", "[system][memory]") {
  // 400 grains settling for 0.3 s among six planes (~3.9 listed pairs and ~1.9 pair contacts per
  // grain). A dense history per listed pair and per particle and wall (64 bytes each, plus a
  // 48-byte reaction per pair) held ~1,030 bytes per particle here, 6 x 64 of them for the walls;
  // the pooled layout holds ~500: 174 of state, 12 per listed pair, 112 per pair contact, 4 per
  // particle and wall, 64 per wall contact.
  System s = settled_box(1, 5, 0.3);
  REQUIRE(s.stats().contacts > s.particles().size());  // a packing, not a gas
  CHECK(s.bytes_per_particle() < 520);
  // The count covers the contacts' histories: at least 64 bytes per contact in force.
  CHECK(s.bytes_per_particle() * s.particles().size() > 64.0 * s.stats().contacts);
}

TEST_CASE("results are bitwise identical for the same seed and independent of the thread count", "[system][determinism]") {
  System a = settled_box(1, 9, 0.05);
  System b = settled_box(1, 9, 0.05);
  System c = settled_box(2, 9, 0.05);
  REQUIRE(a.particles().size() == c.particles().size());
  bool same_ab = true, same_ac = true;
  for (std::size_t i = 0; i < a.particles().size(); ++i) {
    const Vec3 &xa = a.particles().position_m[i], &xb = b.particles().position_m[i], &xc = c.particles().position_m[i];
    same_ab = same_ab && xa.x == xb.x && xa.y == xb.y && xa.z == xb.z;
    same_ac = same_ac && xa.x == xc.x && xa.y == xc.y && xa.z == xc.z && a.particles().id[i] == c.particles().id[i];
  }
  CHECK(same_ab);
  CHECK(same_ac);
  // A different seed gives a different packing.
  System d = settled_box(1, 10, 0.05);
  CHECK(d.particles().position_m[0].x != a.particles().position_m[0].x);
}

TEST_CASE("numerical blow-up stops the run with a message naming the step and the particle", "[system][safety]") {
  const double r = 5e-4;
  PairProps pp;
  System s(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.2));
  s.particles().add({0, 0, 0}, r, 0, rho);
  s.particles().add({0, 0, 0.01}, r, 0, rho);
  s.particles().velocity_m_s[1] = {0, 0, 500.0};  // beyond max_speed_m_s = 100
  try {
    s.step();
    FAIL("no error");
  } catch (const BlowUpError& e) {  // a blow-up a smaller time step may avoid (the evaluator retries it)
    std::string m = e.what();
    CHECK(m.find("step 1 ") != std::string::npos);  // the step in which it happened
    CHECK(m.find("particle id 1") != std::string::npos);
    CHECK(m.find("max_speed_m_s") != std::string::npos);
  }
  // NaN
  System t(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.2));
  t.particles().add({0, 0, 0}, r, 0, rho);
  t.particles().velocity_m_s[0] = {NAN, 0, 0};
  CHECK_THROWS_AS(t.step(), BlowUpError);
  // Deep overlap: two spheres placed on top of each other
  System u(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.2));
  u.particles().add({0, 0, 0}, r, 0, rho);
  u.particles().add({0, 0, 0.2 * r}, r, 0, rho);
  CHECK_THROWS_WITH(u.step(), Catch::Contains("overlap") && Catch::Contains("particle id"));
}

TEST_CASE("a sphere hitting the shared edge of two coplanar mesh triangles rebounds as from a plane", "[system][mesh]") {
  const double r = 1e-3, v0 = 0.3;
  PairProps pp;
  pp.restitution = 0.7;
  pp.friction = 0.0;
  auto run = [&](bool mesh, Vec3 x) {
    System s(one_material_table(1e8, nu, rho, pp), settings_for(r, 1e8, nu, rho, 0.01));
    if (mesh) {
      MeshWall w;
      // One square of two triangles whose diagonal runs through the origin.
      w.mesh = make_plate({0, 0, 0}, 0.01, 0.01, 1, 1, true);
      w.material = 1;
      s.add_mesh(std::move(w));
    } else {
      PlaneWall w;
      w.material = 1;
      s.add_plane(w);
    }
    s.particles().add(x + Vec3{0, 0, r + 1e-6}, r, 0, rho);
    s.particles().velocity_m_s[0] = {0, 0, -v0};
    double peak = 0;
    for (int k = 0; k < 200000; ++k) {
      s.step();
      peak = std::max(peak, s.particles().force_N[0].z);
      if (s.particles().velocity_m_s[0].z > 0 && s.stats().contacts == 0) break;
    }
    return std::pair<double, double>{peak, s.particles().velocity_m_s[0].z};
  };
  auto plane = run(false, {0, 0, 0});
  auto edge = run(true, {0, 0, 0});         // on the shared diagonal edge (and the plate centre)
  auto face = run(true, {0.002, -0.001, 0});  // inside one triangle
  CHECK(edge.first == Approx(plane.first).epsilon(0.01));
  CHECK(edge.second == Approx(plane.second).epsilon(0.01));
  CHECK(face.first == Approx(plane.first).epsilon(0.01));
  CHECK(edge.second == Approx(0.7 * v0).epsilon(0.02));
}

TEST_CASE("bad configs are rejected with the field named", "[config]") {
  json good = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/box_settle.json");
  REQUIRE_NOTHROW(canonical_form(good));
  auto error_field = [&](const std::string& key, const json& value) -> std::string {
    json c = good;
    apply_override(c, key, value);
    try {
      canonical_form(c);
    } catch (const ConfigError& e) {
      return e.field() + " | " + e.what();
    }
    return "accepted";
  };
  CHECK_THAT(error_field("materials.regolith.youngs_modulus_Pa", -5.0),
             Catch::StartsWith("materials.regolith.youngs_modulus_Pa") && Catch::Contains("allowed [1000, 1e+13]"));
  CHECK_THAT(error_field("materials.regolith.poisson_ratio", "soft"), Catch::StartsWith("materials.regolith.poisson_ratio") && Catch::Contains("number"));
  CHECK_THAT(error_field("pairs.regolith-regolith.restitution", 1.5), Catch::StartsWith("pairs.regolith-regolith.restitution"));
  CHECK_THAT(error_field("pairs.regolith-regolith.sliding_frction", 0.3), Catch::StartsWith("pairs.regolith-regolith.sliding_frction") && Catch::Contains("not a known field"));
  CHECK_THAT(error_field("time.step_fraction", 1.5), Catch::StartsWith("time.step_fraction") && Catch::Contains("(0, 1]"));
  CHECK_THAT(error_field("particles.count", 0), Catch::StartsWith("particles.count"));
  CHECK_THAT(error_field("particles.material", "basalt"), Catch::StartsWith("particles.material") && Catch::Contains("unknown material"));
  CHECK_THAT(error_field("experiment", "tumbler"), Catch::StartsWith("experiment"));
  // Keys starting with '_' are comments: accepted anywhere, and not part of the canonical form.
  json commented = good;
  commented["_about"] = "where the values come from";
  commented["materials"]["regolith"]["_source"] = "Table 3.10";
  CHECK(canonical_form(commented) == canonical_form(good));
  // A pair written in the other order addresses the same entry.
  json c = good;
  apply_override(c, "pairs.steel-regolith.sliding_friction", 0.25);
  CHECK(canonical_form(c)["pairs"]["regolith-steel"]["sliding_friction"] == 0.25);
  // A missing pair that meets in the run is named at run time.
  json m = good;
  m["pairs"].erase("regolith-steel");
  RunContext ctx;
  ctx.threads = 1;
  CHECK_THROWS_WITH(run_experiment(m, ctx), Catch::Contains("pairs.regolith-steel"));
}

TEST_CASE("canonical form fills defaults and is the same for equivalent configs", "[config]") {
  json good = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/box_settle.json");
  json a = canonical_form(good);
  CHECK(a["time"]["step_fraction"] == 0.2);
  CHECK(a["pairs"]["regolith-regolith"]["dynamic_friction"] == 0.5);
  CHECK(a["engine_version"].get<std::string>().size() > 0);
  json swapped = good;
  swapped["pairs"]["steel-regolith"] = swapped["pairs"]["regolith-steel"];
  swapped["pairs"].erase("regolith-steel");
  swapped["time"] = {{"step_fraction", 0.2}};
  CHECK(canonical_form(swapped) == a);
}

TEST_CASE("a blown-up run is retried with half the time step, at most twice, and says so", "[system][safety]") {
  // A stand-in for the engine that blows up above a step fraction: the policy, not the physics
  // (the engine's blow-ups themselves are tested above).
  std::vector<double> seen;
  auto blows_up_above = [&](double limit) {
    return [&seen, limit](const json& c, const RunContext&) -> json {
      const double f = c.contains("time") ? c["time"]["step_fraction"].get<double>() : 0.2;
      seen.push_back(f);
      if (f > limit) throw BlowUpError("speed 52 m/s exceeds max_speed_m_s = 50 (test)");
      return {{"value", 1.0}};
    };
  };
  RunContext ctx;
  json config = {{"experiment", "x"}, {"time", {{"step_fraction", 0.2}}}};
  json r = run_with_blow_up_retries(config, ctx, blows_up_above(0.06));
  CHECK(seen == std::vector<double>{0.2, 0.1, 0.05});
  CHECK(r["value"] == 1.0);
  CHECK(r["time_step_fraction_used"].get<double>() == Approx(0.05));
  REQUIRE(r["blow_up_retries"].size() == 2);
  CHECK(r["blow_up_retries"][0]["step_fraction"].get<double>() == Approx(0.2));
  CHECK(r["blow_up_retries"][1]["message"].get<std::string>().find("52 m/s") != std::string::npos);
  // A run that does not blow up is untouched: one call, no record.
  seen.clear();
  json clean = run_with_blow_up_retries(config, ctx, blows_up_above(1.0));
  CHECK(seen.size() == 1);
  CHECK_FALSE(clean.contains("blow_up_retries"));
  // No time block: the engine's default fraction is the one halved.
  seen.clear();
  run_with_blow_up_retries(json{{"experiment", "x"}}, ctx, blows_up_above(0.15));
  CHECK(seen == std::vector<double>{0.2, 0.1});
  // Still blowing up after two retries: one error with every attempt's message.
  seen.clear();
  try {
    run_with_blow_up_retries(config, ctx, blows_up_above(0.0));
    FAIL("no error");
  } catch (const BlowUpError& e) {
    const std::string m = e.what();
    CHECK(seen.size() == 3);
    CHECK(m.find("blew up 3 times") != std::string::npos);
    CHECK(m.find("at time.step_fraction 0.050000") != std::string::npos);
  }
  // Other stops (a cancelled run, a timed-out stage) are not retried.
  int calls = 0;
  auto cancelled = [&](const json&, const RunContext&) -> json {
    ++calls;
    throw SimulationError("cancelled at step 10");
  };
  CHECK_THROWS_WITH(run_with_blow_up_retries(config, ctx, cancelled), "cancelled at step 10");
  CHECK(calls == 1);
}

TEST_CASE("an array of objects is read entry by entry, and a bad one is named by its index", "[config]") {
  const json doc = json::parse(R"({"job": {"targets": [{"name": "a"}, {"name": "b"}], "none": [], "one": 3, "bad": [{"name": "x"}, 7]}})");
  FieldReader job = FieldReader(doc, "", nullptr).object("job");
  std::vector<std::string> names;
  for (const FieldReader& t : job.objects("targets", "target objects", 1)) names.push_back(t.path() + "=" + t.text("name"));
  CHECK(names == std::vector<std::string>{"job.targets[0]=a", "job.targets[1]=b"});
  CHECK(job.objects("none", "target objects").empty());
  auto error = [&](const std::string& key, size_t min_count) -> std::string {
    try {
      job.objects(key, "target objects", min_count);
    } catch (const ConfigError& e) {
      return e.field() + " | " + e.what();
    }
    return "accepted";
  };
  CHECK_THAT(error("none", 1), Catch::StartsWith("job.none |") && Catch::Contains("non-empty array of target objects"));
  CHECK_THAT(error("one", 0), Catch::StartsWith("job.one |") && Catch::Contains("an array of target objects, got number"));
  CHECK_THAT(error("bad", 0), Catch::StartsWith("job.bad[1] |") && Catch::Contains("must be a JSON object"));
  CHECK_THAT(error("missing", 0), Catch::StartsWith("job.missing |") && Catch::Contains("required"));
}

TEST_CASE("pair forces conserve momentum and angular momentum: the reactions gathered onto the second particles balance every contact",
          "[system][momentum]") {
  // 343 grains on a jittered lattice 1 % closer than touching (radii within 1 %), with random velocities and spins,
  // no walls, no gravity: every force and torque is a pair's. Newton's third law makes the forces
  // sum to zero; the torques about the origin sum to zero too, since a pair's tangential torques
  // have the lever arms a_i + a_j = the distance between the centres (pair_contact.hpp) and its
  // rolling torques are opposite. Both to rounding, at each of 12 steps as contacts begin and end.
  // (Without adhesion: a JKR contact in tension keeps the lever arms r_i + r_j, longer than the
  // distance, which leaves |overlap| n x F_t of torque unbalanced; docs/engine.md.)
  PairProps pp;
  pp.restitution = 0.5;
  pp.friction = 0.5;
  pp.rolling = 0.2;
  pp.rolling_model = "epsd2";
  const double r = 5e-4;
  System s(one_material_table(E, nu, rho, pp), settings_for(r, E, nu, rho, 0.2));
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  const double spacing = 2 * r * 0.99;
  for (int a = 0; a < 7; ++a)
    for (int b = 0; b < 7; ++b)
      for (int c = 0; c < 7; ++c) {
        const Vec3 x{(a - 3) * spacing + 0.002 * r * u(rng), (b - 3) * spacing + 0.002 * r * u(rng), (c - 3) * spacing + 0.002 * r * u(rng)};
        s.particles().add(x, r * (1 + 0.01 * u(rng)), 0, rho);
      }
  for (std::size_t i = 0; i < s.particles().size(); ++i) {
    s.particles().velocity_m_s[i] = {0.05 * u(rng), 0.05 * u(rng), 0.05 * u(rng)};
    s.particles().angular_velocity_rad_s[i] = {50 * u(rng), 50 * u(rng), 50 * u(rng)};
  }
  double worst_force = 0, worst_torque = 0;
  std::size_t fewest_contacts = s.particles().size() * 10;
  for (int step = 0; step < 12; ++step) {
    s.step();
    const Particles& p = s.particles();
    Vec3 force{}, torque{};
    double force_scale = 0, torque_scale = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      force += p.force_N[i];
      torque += p.torque_N_m[i] + cross(p.position_m[i], p.force_N[i]);
      force_scale += norm(p.force_N[i]);
      torque_scale += norm(p.torque_N_m[i]) + norm(p.position_m[i]) * norm(p.force_N[i]);
    }
    worst_force = std::max(worst_force, norm(force) / force_scale);
    worst_torque = std::max(worst_torque, norm(torque) / torque_scale);
    fewest_contacts = std::min(fewest_contacts, s.stats().contacts);
  }
  REQUIRE(fewest_contacts > 2 * s.particles().size());  // many pairs in contact throughout
  CHECK(worst_force < 1e-12);
  CHECK(worst_torque < 1e-12);
}
