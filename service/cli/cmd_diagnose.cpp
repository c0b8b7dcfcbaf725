// regocal diagnose JOB.json --db FILE --out DIR [--threads N] [--transfer-from REPORT.json]
// Model-gap diagnosis of a diagnosis spec (optimizer/diagnosis/diagnosis.hpp): gap map, effect
// attribution, held-out shrinkage. Every DEM run goes through the database's run cache.
// --transfer-from: another diagnosis's diagnosis.json, the source of the spec's `transfers`.
#include <filesystem>
#include <iostream>

#include "db/cached_evaluator.hpp"
#include "db/database.hpp"
#include "engine/io/svg_plot.hpp"
#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/diagnosis_markdown.hpp"
#include "optimizer/diagnosis/diagnosis_plots.hpp"
#include "service/cli/command.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage = "diagnose JOB.json --db FILE --out DIR [--threads N] [--transfer-from REPORT.json]";

int diagnose_command(const Args& args) {
  ArgParser p(args);
  auto db_path = p.option("db");
  auto out_dir = p.option("out");
  int threads = p.integer_option("threads", 0, 0, 256);
  auto transfer_from = p.option("transfer-from");
  auto pos = p.positionals();
  if (pos.size() != 1) throw UsageError("expected exactly one diagnosis JOB.json");
  if (!db_path) throw UsageError("--db FILE is required");
  if (!out_dir) throw UsageError("--out DIR is required");
  DiagnosisSpec spec = load_diagnosis_spec(pos[0]);
  json source;
  if (transfer_from) {
    if (spec.transfers.empty()) throw UsageError("--transfer-from given, but the spec has no 'transfers'");
    source = load_json_file(*transfer_from);
    if (!source.is_object() || !source.contains("final_parameters") || !source.contains("incumbent")) {
      throw UsageError("--transfer-from " + *transfer_from + ": not a diagnosis report (no 'incumbent' / 'final_parameters')");
    }
  }
  ensure_directory(*out_dir);
  Database db(*db_path);
  EngineEvaluator engine;
  CachedEvaluator cached(db, engine);
  DiagnosisOptions options;
  options.threads = threads;
  if (transfer_from) options.transfer_source = &source;
  options.progress = [](const DiagnosisProgress& pr) {
    std::cerr << "[" << pr.stage << "] " << pr.message << " (" << pr.evaluations << " evaluations, " << pr.cached << " cached)\n";
  };
  DiagnosisReport report = diagnose(spec, cached, options);
  json j = to_json(report);
  j["plots"] = write_diagnosis_plots(report, *out_dir);
  const std::string path = (std::filesystem::path(*out_dir) / "diagnosis.json").string();
  write_json_file(path, j);
  const std::string md_path = (std::filesystem::path(*out_dir) / "report.md").string();
  write_text_file(md_path, diagnosis_markdown(j));
  std::cout << "diagnosis '" << spec.name << "': chi2 " << report.gap_map.chi2 << " on " << report.gap_map.dof << " dof (p "
            << report.gap_map.p_value << "), selected " << report.selected.size() << " effect(s), unattributed fraction "
            << report.unattributed_fraction << "\n";
  for (const auto& e : report.effects) {
    std::cout << "  " << e.name << ": score " << e.score << ", absorbed " << e.absorbed_fraction << (e.accepted ? ", ACCEPTED" : "")
              << " - " << e.reason << "\n";
  }
  std::cout << "result: " << path << " (report: " << md_path << ")\n";
  return 0;
}

const Command command("diagnose", kUsage, diagnose_command);

}  // namespace

}  // namespace regocal::cli
