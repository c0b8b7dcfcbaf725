// Replicates with common random numbers (engine/evaluator/replicates.hpp): parsing, expansion,
// aggregation, the same seeds at every point, and the engine's concurrent batch.
#include <catch2/catch.hpp>

#include <cmath>
#include <map>
#include <mutex>
#include <set>

#include "engine/evaluator/replicates.hpp"

using namespace regocal;

namespace {

// Records the seed and friction of every config it is given; the result depends on both.
class SeedRecorder final : public Evaluator {
 public:
  Evaluation evaluate(const json& config, const RunContext&) override {
    std::lock_guard<std::mutex> g(mutex_);
    const double mu = config.at("mu").get<double>();
    const std::int64_t seed = config.at("seed").get<std::int64_t>();
    seen[mu].insert(seed);
    if (config.contains("replicates")) replicates_leaked = true;
    Evaluation e;
    e.result = {{"angles_deg", {{"h_over_r", 20.0 + 10.0 * mu + static_cast<double>(seed)}}},
                {"valid", seed != 13},
                {"fidelity", "quick"},
                {"label", "seed " + std::to_string(seed)},
                {"heap", {{"x_m", json::array({seed, seed})}}}};
    return e;
  }
  std::vector<Evaluation> evaluate_batch(const std::vector<json>& configs, const RunContext& context) override {
    return evaluate_with_replicates(configs, context, [this](const std::vector<json>& singles, const RunContext& c) {
      std::vector<Evaluation> out;
      for (const auto& s : singles) out.push_back(evaluate(s, c));
      return out;
    });
  }
  std::map<double, std::set<std::int64_t>> seen;
  bool replicates_leaked = false;

 private:
  std::mutex mutex_;
};

json point(double mu, const json& replicates) { return {{"mu", mu}, {"replicates", replicates}}; }

}  // namespace

TEST_CASE("replicates: seeds from a list (sorted) or a count from the config's seed", "[replicates]") {
  CHECK(replicate_seeds(json{{"replicates", {{"seeds", {5, 2, 9}}}}}) == std::vector<std::int64_t>{2, 5, 9});
  CHECK(replicate_seeds(json{{"replicates", {{"count", 3}}}}) == std::vector<std::int64_t>{1, 2, 3});
  CHECK(replicate_seeds(json{{"seed", 40}, {"replicates", {{"count", 2}}}}) == std::vector<std::int64_t>{40, 41});
  auto singles = expand_replicates(json{{"mu", 0.5}, {"seed", 7}, {"replicates", {{"seeds", {3, 1}}}}});
  REQUIRE(singles.size() == 2);
  CHECK(singles[0] == json{{"mu", 0.5}, {"seed", 1}});
  CHECK(singles[1] == json{{"mu", 0.5}, {"seed", 3}});
}

TEST_CASE("replicates: bad requests name the field and the allowed range", "[replicates]") {
  auto fails_with = [](const json& r, const std::string& field) {
    INFO(r.dump());
    try {
      replicate_seeds(json{{"replicates", r}});
      FAIL("accepted");
    } catch (const ConfigError& e) {
      CHECK(std::string(e.what()).find(field) != std::string::npos);
    }
  };
  fails_with({{"count", 0}}, "replicates.count");
  fails_with({{"count", 65}}, "[1, 64]");
  fails_with({{"seeds", json::array()}}, "replicates.seeds");
  fails_with({{"seeds", {1, -2}}}, "replicates.seeds[1]");
  fails_with({{"seeds", {4, 4}}}, "twice");
  fails_with({{"seeds", {1}}, {"count", 1}}, "exactly one");
  fails_with({{"sedes", {1}}}, "replicates.sedes");
  fails_with(json(3), "replicates");
}

TEST_CASE("replicates: every parameter point gets the same seeds (common random numbers)", "[replicates]") {
  SeedRecorder rec;
  RunContext ctx;
  auto out = rec.evaluate_batch({point(0.2, {{"count", 4}}), point(0.8, {{"count", 4}}), point(0.5, {{"seeds", {9, 3}}})}, ctx);
  CHECK_FALSE(rec.replicates_leaked);
  CHECK(rec.seen[0.2] == std::set<std::int64_t>{1, 2, 3, 4});
  CHECK(rec.seen[0.8] == rec.seen[0.2]);
  CHECK(rec.seen[0.5] == std::set<std::int64_t>{3, 9});
  // Seed noise cancels in a difference between points: 10 (0.8 - 0.2) exactly.
  CHECK(out[1].result["angles_deg"]["h_over_r"].get<double>() - out[0].result["angles_deg"]["h_over_r"].get<double>() ==
        Approx(6.0).epsilon(1e-12));
}

TEST_CASE("replicates: the aggregate holds means at the usual paths, sample sds in seed_sd, per-seed values", "[replicates]") {
  SeedRecorder rec;
  RunContext ctx;
  json r = rec.evaluate_batch({point(0.5, {{"seeds", {1, 2, 3, 6}}})}, ctx).front().result;
  // 25 + seed over seeds 1, 2, 3, 6: mean 28, sample sd sqrt(14/3).
  CHECK(r["angles_deg"]["h_over_r"].get<double>() == Approx(28.0).epsilon(1e-12));
  CHECK(r["seed_sd"]["angles_deg"]["h_over_r"].get<double>() == Approx(std::sqrt(14.0 / 3.0)).epsilon(1e-12));
  CHECK(r["replicates"]["per_seed"]["angles_deg.h_over_r"] == json({26.0, 27.0, 28.0, 31.0}));
  CHECK(r["replicates"]["seeds"] == json({1, 2, 3, 6}));
  CHECK(r["replicates"]["count"] == 4);
  CHECK(r["replicates"]["valid_count"] == 4);
  CHECK(r["valid"] == true);
  CHECK(r["fidelity"] == "quick");  // every seed agrees
  CHECK_FALSE(r.contains("label"));  // seeds disagree
  CHECK_FALSE(r["heap"].contains("x_m"));  // arrays are per seed, not aggregated
  // One invalid seed makes the aggregate invalid and is counted.
  json bad = rec.evaluate_batch({point(0.5, {{"seeds", {12, 13}}})}, ctx).front().result;
  CHECK(bad["valid"] == false);
  CHECK(bad["replicates"]["valid_count"] == 1);
  // One seed: sd 0.
  json one = rec.evaluate_batch({point(0.5, {{"count", 1}})}, ctx).front().result;
  CHECK(one["seed_sd"]["angles_deg"]["h_over_r"].get<double>() == 0.0);
}

TEST_CASE("replicates: the canonical form replaces seed by the sorted seed set", "[replicates]") {
  auto canon = [](const json& c) {
    json out = c;
    if (!out.contains("seed")) out["seed"] = 1;
    return out;
  };
  json a = canonical_replicate_form(json{{"mu", 0.5}, {"replicates", {{"seeds", {3, 1}}}}}, canon);
  json b = canonical_replicate_form(json{{"mu", 0.5}, {"seed", 1}, {"replicates", {{"count", 3}}}}, canon);
  CHECK(a == json{{"mu", 0.5}, {"replicates", {{"seeds", {1, 3}}}}});
  CHECK(b == json{{"mu", 0.5}, {"replicates", {{"seeds", {1, 2, 3}}}}});
  CHECK(a != b);
}

TEST_CASE("replicates: the engine runs the seeds side by side and aggregates exactly the single runs", "[replicates]") {
  json c = load_json_file(std::string(REGOCAL_SOURCE_DIR) + "/configs/experiments/box_settle.json");
  c["particles"]["count"] = 150;
  c["box"] = {{"size_m", {0.01, 0.01, 0.02}}, {"wall_material", "steel"}, {"fill_height_m", 0.02}};
  c["settle"] = {{"max_time_s", 0.02}, {"kinetic_energy_per_particle_J", 1e-12}};
  EngineEvaluator engine;
  RunContext two;
  two.threads = 2;  // two single-thread runs at once
  json rep = c;
  rep["replicates"] = {{"seeds", {11, 4}}};
  const json agg = engine.evaluate(rep, two).result;
  RunContext one;
  one.threads = 1;
  json c4 = c, c11 = c;
  c4["seed"] = 4;
  c11["seed"] = 11;
  const json r4 = engine.evaluate(c4, one).result, r11 = engine.evaluate(c11, one).result;
  for (const char* field : {"packing_fraction", "kinetic_energy_per_particle_J", "steps"}) {
    INFO(field);
    REQUIRE(r4.contains(field));
    const double a = r4[field].get<double>(), b = r11[field].get<double>();
    CHECK(agg[field].get<double>() == (a / 2 + b / 2));
    CHECK(agg["seed_sd"][field].get<double>() == Approx(std::abs(a - b) / std::sqrt(2.0)).epsilon(1e-12));
  }
  CHECK(agg["replicates"]["seeds"] == json({4, 11}));
  // The poured bed's bulk density (Tables 3.3, 3.4): packing fraction x grain density (2500 kg/m^3).
  CHECK(r4["bulk_density_kg_m3"].get<double>() == Approx(r4["packing_fraction"].get<double>() * 2500.0).epsilon(1e-12));
  CHECK(canonical_run_form(rep)["replicates"]["seeds"] == json({4, 11}));
  CHECK_FALSE(canonical_run_form(rep).contains("seed"));
}
