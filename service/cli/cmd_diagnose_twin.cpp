// regocal diagnose-twin [--quick] [--out DIR] [--replicates N] [--coefficients stylised|engine]
//                      [--refits calibration|local]
// The twin harness (optimizer/diagnosis/twin.hpp) on the reduced lab model: hidden effects at 1, 2
// and 4 noise sigma, null and missing-effect twins; writes twin.json and twin_confusion.svg.
// --quick: one noise realisation per cell (the CI matrix, tests/optimizer/diagnosis_twin_test.cpp); default: 5.
// --coefficients: the reduced model's set, "stylised" (default) or "engine" (fitted to the DEM's own
// heaps, optimizer/diagnosis/reduced_lab.hpp).
// --refits: how each twin's diagnosis refits its candidates (DiagnosisSpec::refits, diagnosis.hpp).
#include <filesystem>
#include <iostream>

#include "engine/io/svg_plot.hpp"
#include "optimizer/diagnosis/diagnosis_plots.hpp"
#include "optimizer/diagnosis/twin.hpp"
#include "service/cli/command.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage = "diagnose-twin [--quick] [--out DIR] [--replicates N] [--coefficients stylised|engine] [--refits calibration|local]";

int twin_command(const Args& args) {
  ArgParser p(args);
  bool quick = p.flag("quick");
  std::string out = p.option("out").value_or("diagnose-twin");
  int replicates = p.integer_option("replicates", quick ? 1 : 5, 1, 100);
  TwinOptions o;
  o.replicates = replicates;
  o.coefficients = coefficients_option(p);
  o.refits = p.option("refits").value_or("calibration");
  if (o.refits != "calibration" && o.refits != "local") throw UsageError("--refits must be 'calibration' or 'local', not '" + o.refits + "'");
  if (!p.positionals().empty()) throw UsageError("diagnose-twin takes no positional arguments");
  o.progress = [](const TwinCase& c, int done, int total) {
    std::cerr << "\r" << done << "/" << total << " " << c.truth << " @" << c.magnitude << " sigma -> " << c.verdict << "          " << std::flush;
  };
  TwinReport r = run_twin_matrix(o);
  std::cerr << "\n";
  ensure_directory(out);
  json j = to_json(r);
  j["quick"] = quick;
  j["replicates"] = replicates;
  j["plot"] = write_twin_plot(r, out);
  const std::string path = (std::filesystem::path(out) / "twin.json").string();
  write_json_file(path, j);
  std::cout << "twin matrix (" << r.evaluator << "): ";
  for (const auto& [m, v] : r.recall) std::cout << "recall@" << m << "sigma " << v << ", ";
  std::cout << "false flags " << r.false_flag_rate << ", wrong attributions " << r.wrong_attribution_rate << ", model evaluations "
            << j.at("simulated").get<int>() << " (refits: " << r.refits << ")\nresult: " << path << "\n";
  return 0;
}

const Command command("diagnose-twin", kUsage, twin_command);

}  // namespace

}  // namespace regocal::cli
