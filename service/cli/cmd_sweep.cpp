// regocal sweep CONFIG.json --param dotted.key --values a,b,c [--seeds 1,2,3] [--set k=v ...]
//                [--jobs N] [--threads N] [--db FILE] --out DIR
// Runs the points through the Evaluator seam: the embedded engine, or with --db the run cache in
// front of it (a point already simulated with the same canonical config is served from the store).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

#include "engine/evaluator/evaluator.hpp"
#include "service/cli/command.hpp"
#include "service/common/cached_engine.hpp"
#include "service/common/run_output.hpp"
#include "optimizer/fit/response_laws.hpp"
#include "service/common/sweep.hpp"

namespace regocal::cli {
namespace {

int sweep(const Args& args) {
  ArgParser a(args);
  auto out = a.option("out");
  auto param = a.option("param");
  auto values = a.option("values");
  auto seeds = a.option("seeds");
  auto db_path = a.option("db");
  auto sets = a.options("set");
  const int jobs = a.integer_option("jobs", 1, 1, 64);
  const int threads = a.threads();
  const std::string config_path = a.single_positional("CONFIG.json");
  const std::string out_dir = required(out, "--out DIR is required");
  SweepSpec spec;
  spec.param = required(param, "--param dotted.key is required");
  // Every point runs at the sweep's seeds (--seeds, default the config's own), which set "seed"
  // last: a swept seed would be overwritten and every point would be the same run.
  if (spec.param == "seed") throw UsageError("--param seed is not swept (every point runs at --seeds); use --seeds 1,2,3");
  const std::string value_list = required(values, "--values a,b,c is required");

  spec.base_config = load_json_file(config_path);
  for (const auto& s : sets) apply_override(spec.base_config, s);
  spec.values = parse_value_list(value_list);
  if (seeds) {
    for (const auto& s : parse_value_list(*seeds)) {
      if (!s.is_number_integer()) throw UsageError("--seeds must be integers, got '" + s.dump() + "'");
      spec.seeds.push_back(s.get<long>());
    }
  }
  spec.jobs = jobs;
  spec.threads = threads;
  spec.out_dir = out_dir;
  plan_sweep(spec);  // validate every point before creating anything
  ensure_directory(out_dir);

  RunContext ctx;
  ctx.threads = threads;
  ctx.progress = terminal_progress();
  EngineEvaluator engine;
  std::optional<CachedEngine> cache;
  Evaluator* evaluator = &engine_or_farm(engine);
  if (db_path) {
    evaluator = &cache.emplace(*db_path).evaluator();
    spec.use_batch = jobs > 1;  // the cache splits threads among its own workers
  }
  // Under mpirun one point per worker rank at a time, each failing on its own (as with --jobs).
  if (const MpiFarmEvaluator* farm = mpi_farm()) {
    spec.jobs = std::max(spec.jobs, farm->worker_ranks());
    spec.use_batch = false;
  }
  std::vector<SweepPoint> points = run_sweep(spec, *evaluator, ctx);
  std::cerr << "\n";
  write_sweep_csv(out_dir + "/sweep.csv", spec, points);
  write_sweep_svgs(out_dir, spec, points);
  int failed = 0;
  for (const auto& p : points) {
    const json angles = p.result.is_object() ? p.result.value("angles_deg", json::object()) : json::object();
    std::cout << spec.param << "=" << p.value.dump() << " seed " << p.seed;
    if (!p.error.empty()) {
      std::cout << "  FAILED: " << p.error << "\n";
      ++failed;
      continue;
    }
    std::cout << "  h_over_r " << angles.value("h_over_r", 0.0) << " deg  bottom " << angles.value("bottom", 0.0)
              << " deg  wall " << p.result.value("wall_s", 0.0) << " s" << (p.cached ? "  (cached)" : "") << "\n";
  }
  std::cout << "wrote " << out_dir << "/sweep.csv and " << out_dir << "/angle_*.svg\n";
  return failed ? 1 : 0;
}

// regocal fit-law SWEEP.csv --law logistic|linear [--angle h_over_r] [--x-scale S] [--include-invalid] [--out FIT.json]
// Fits the seed's law (eq 4.1 logistic in friction, eq 4.2 linear in surface energy) to a sweep's
// angle column with Ceres; every valid row is one point (seeds are separate points). --x-scale
// multiplies the swept value first (1000 turns J/m^2 into the seed's mJ/m^2).
int fit_law(const Args& args) {
  ArgParser a(args);
  const std::string law = a.option("law").value_or("logistic");
  const std::string angle = a.option("angle").value_or("h_over_r");
  const double scale = std::stod(a.option("x-scale").value_or("1"));
  auto out = a.option("out");
  // h/r is defined on heaps the band operators reject (too flat for a bottom band): allow them.
  const bool include_invalid = a.flag("include-invalid");
  const std::string csv_path = a.single_positional("SWEEP.csv");
  if (law != "logistic" && law != "linear") throw UsageError("--law must be logistic or linear");
  std::ifstream in(csv_path);
  if (!in) throw std::runtime_error("cannot open " + csv_path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    std::string h;
    while (std::getline(ss, h, ',')) header.push_back(h);
  }
  int col = -1, valid_col = -1;
  for (size_t i = 0; i < header.size(); ++i) {
    if (header[i] == "angle_" + angle + "_deg") col = static_cast<int>(i);
    if (header[i] == "valid") valid_col = static_cast<int>(i);
  }
  if (col < 0) throw UsageError("no column angle_" + angle + "_deg in " + csv_path);
  std::vector<double> x, y;
  int skipped = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string v;
    while (std::getline(ss, v, ',')) f.push_back(v);
    if (static_cast<int>(f.size()) <= col) continue;
    const double yv = std::strtod(f[col].c_str(), nullptr);
    if ((!include_invalid && valid_col >= 0 && f[valid_col] != "1") || !std::isfinite(yv)) {
      ++skipped;
      continue;
    }
    x.push_back(scale * std::stod(f[0]));
    y.push_back(yv);
  }
  LawFit fit = law == "logistic" ? fit_logistic_law(x, y) : fit_linear_law(x, y);
  json j = fit.to_json();
  j["angle"] = angle;
  j["x"] = header[0];
  j["x_scale"] = scale;
  j["rows_skipped_invalid"] = skipped;
  if (out) write_json_file(*out, j);
  std::cout << j.dump(2) << "\n";
  return 0;
}

const Command fit_command("fit-law",
                          "fit-law SWEEP.csv --law logistic|linear [--angle h_over_r] [--x-scale S] [--include-invalid] [--out FIT.json]",
                          fit_law);

const Command command("sweep",
                      "sweep CONFIG.json --param dotted.key --values a,b,c [--seeds 1,2,3] [--set k=v ...] [--jobs N] "
                      "[--threads N] [--db FILE] --out DIR",
                      sweep);

}  // namespace
}  // namespace regocal::cli
