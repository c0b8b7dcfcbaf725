// regocal diagnose-twin [--quick] [--out DIR] [--replicates N] [--coefficients stylised|engine]
//                      [--refits calibration|local]
// regocal diagnose-twin --engine [--quick] [--spec DESIGN.json] [--db FILE] [--out DIR] [--replicates N] [--threads N]
// The twin harness (optimizer/diagnosis/twin.hpp) on the reduced lab model: hidden effects at 1, 2
// and 4 noise sigma, null and missing-effect twins; writes twin.json and twin_confusion.svg.
// --engine: the twins' data are made by the DEM itself (optimizer/diagnosis/engine_twin.hpp) on the
// design DESIGN.json (default configs/jobs/engine_twin_design.json), at its magnitudes (2 and 4
// sigma) with 3 realisations (--quick: 1); every run goes through the run cache FILE (default
// DIR/runs.db), so a matrix cut off goes on where it stopped.
// --quick: one noise realisation per cell (the CI matrix, tests/optimizer/diagnosis_twin_test.cpp); default: 5.
// --coefficients: the reduced model's set, "stylised" (default) or "engine" (fitted to the DEM's own
// heaps, optimizer/diagnosis/reduced_lab.hpp).
// --refits: how each twin's diagnosis refits its candidates (DiagnosisSpec::refits, diagnosis.hpp).
#include <filesystem>
#include <iostream>

#include "engine/io/svg_plot.hpp"
#include "optimizer/diagnosis/diagnosis_plots.hpp"
#include "optimizer/diagnosis/engine_twin.hpp"
#include "optimizer/diagnosis/twin.hpp"
#include "service/cli/command.hpp"
#include "service/common/cached_engine.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage =
    "diagnose-twin [--quick] [--out DIR] [--replicates N] [--coefficients stylised|engine] [--refits calibration|local]\n"
    "       diagnose-twin --engine [--quick] [--spec DESIGN.json] [--db FILE] [--out DIR] [--replicates N] [--threads N]";

// Writes twin.json (with `extra` fields) and the confusion plot; prints the summary line.
int write_twin_report(const TwinReport& r, const std::string& out, json extra) {
  ensure_directory(out);
  json j = to_json(r);
  for (auto& [k, v] : extra.items()) j[k] = v;
  j["plot"] = write_twin_plot(r, out);
  const std::string path = (std::filesystem::path(out) / "twin.json").string();
  write_json_file(path, j);
  std::cout << "twin matrix (" << r.evaluator << "): ";
  for (const auto& [m, v] : r.recall) std::cout << "recall@" << m << "sigma " << v << ", ";
  std::cout << "false flags " << r.false_flag_rate << ", wrong attributions " << r.wrong_attribution_rate << ", model evaluations "
            << j.at("simulated").get<int>() << " (refits: " << r.refits << ")\nresult: " << path << "\n";
  return 0;
}

void print_case(const TwinCase& c, int done, int total) {
  std::cerr << "\r" << done << "/" << total << " " << c.truth << " @" << c.magnitude << " sigma -> " << c.verdict << "          " << std::flush;
}

int engine_twin_command(ArgParser& p, bool quick, const std::string& out) {
  const std::string design_path = p.option("spec").value_or("configs/jobs/engine_twin_design.json");
  const std::string db = p.option("db").value_or((std::filesystem::path(out) / "runs.db").string());
  EngineTwinOptions o;
  o.replicates = p.integer_option("replicates", quick ? 1 : 3, 1, 20);
  o.threads = p.integer_option("threads", 0, 0, 1024);
  if (!p.positionals().empty()) throw UsageError("diagnose-twin takes no positional arguments");
  if (!std::filesystem::exists(design_path)) throw UsageError("--spec " + design_path + ": no such file (run from the repository, or give --spec)");
  const EngineTwinDesign design = load_engine_twin_design(design_path);
  ensure_directory(out);
  CachedEngine cache(db);
  o.data_progress = [](const std::string& m) { std::cerr << "\n[data] " << m << std::flush; };
  int twins_done = 0;
  o.progress = [&twins_done](const TwinCase& c, int done, int total) {
    twins_done = done;
    std::cerr << "\n[twin " << done << "/" << total << "] " << c.truth << " @" << c.magnitude << " sigma (realisation " << c.replicate + 1
              << "): " << c.verdict << ", " << c.simulated << " runs simulated" << std::flush;
  };
  o.diagnosis_progress = [&twins_done](const DiagnosisProgress& pr) {
    std::cerr << "\r[twin " << twins_done + 1 << ", " << pr.stage << "] " << pr.message << " (" << pr.evaluations << " evaluations, "
              << pr.cached << " cached, elapsed " << static_cast<int>(pr.elapsed_s) << " s)      " << std::flush;
  };
  const json extra = {{"quick", quick}, {"replicates", o.replicates}, {"design", design_path}, {"db", db}};
  // twin.json after every twin ("complete": false until the last), so a matrix cut off still shows
  // what it found; rerun with the same --db, it replays the twins done from the cache.
  o.checkpoint = [&](const TwinReport& so_far) {
    json j = to_json(so_far);
    for (auto& [k, v] : extra.items()) j[k] = v;
    j["complete"] = false;
    write_json_file((std::filesystem::path(out) / "twin.json").string(), j);
  };
  const TwinReport r = run_engine_twin_matrix(design, cache.evaluator(), o);
  std::cerr << "\n";
  json full = extra;
  full["complete"] = true;
  return write_twin_report(r, out, full);
}

int twin_command(const Args& args) {
  ArgParser p(args);
  bool quick = p.flag("quick");
  std::string out = p.option("out").value_or("diagnose-twin");
  if (p.flag("engine")) return engine_twin_command(p, quick, out);
  int replicates = p.integer_option("replicates", quick ? 1 : 5, 1, 100);
  TwinOptions o;
  o.replicates = replicates;
  o.coefficients = coefficients_option(p);
  o.refits = p.option("refits").value_or("calibration");
  if (o.refits != "calibration" && o.refits != "local") throw UsageError("--refits must be 'calibration' or 'local', not '" + o.refits + "'");
  if (!p.positionals().empty()) throw UsageError("diagnose-twin takes no positional arguments");
  o.progress = [](const TwinCase& c, int done, int total) { print_case(c, done, total); };
  TwinReport r = run_twin_matrix(o);
  std::cerr << "\n";
  return write_twin_report(r, out, {{"quick", quick}, {"replicates", replicates}});
}

const Command command("diagnose-twin", kUsage, twin_command);

}  // namespace

}  // namespace regocal::cli
