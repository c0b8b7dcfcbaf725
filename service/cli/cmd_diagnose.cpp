// regocal diagnose (JOB.json | --simulant SHEET.json [--plan]) --db FILE --out DIR [--threads N] [--transfer-from REPORT.json]
// Model-gap diagnosis of a diagnosis spec (optimizer/diagnosis/diagnosis.hpp): gap map, effect
// attribution, held-out shrinkage. Every DEM run goes through the database's run cache.
// --transfer-from: another diagnosis's diagnosis.json, the source of the spec's `transfers`.
// --simulant: the spec is built from the sheet (service/common/simulant_job.hpp) and written to
// DIR/diagnosis_spec.json first, so it can be read and rerun.
#include <filesystem>
#include <iostream>

#include "engine/io/svg_plot.hpp"
#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/diagnosis_markdown.hpp"
#include "optimizer/diagnosis/diagnosis_plots.hpp"
#include "service/cli/command.hpp"
#include "service/common/calibration_output.hpp"
#include "service/common/cached_engine.hpp"
#include "service/common/mpi_farm.hpp"
#include "service/common/job_input.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage = "diagnose (JOB.json | --simulant SHEET.json [--plan]) --db FILE --out DIR [--threads N] [--transfer-from REPORT.json]";

int diagnose_command(const Args& args) {
  ArgParser p(args);
  std::optional<std::string> transfer_from;
  const CachedJobArgs a = read_job_or_sheet_args(p, "diagnosis JOB.json", false, [&] { transfer_from = p.option("transfer-from"); });
  const JobInput input = diagnosis_input(a.job, a.simulant);
  DiagnosisSpec spec = parse_diagnosis_input(input);
  if (!input.sheet.empty()) {
    ensure_directory(a.out);
    const std::string spec_path = (std::filesystem::path(a.out) / "diagnosis_spec.json").string();
    write_text_file(spec_path, input.job.dump(2) + "\n");
    std::cout << "diagnosis spec built from the sheet: " << spec_path << " (" << spec.job.targets.size() << " targets, "
              << spec.job.parameters.size() << " parameters, " << spec.effects.size() << " effects to try)\n";
    if (a.plan_only) return 0;
  }
  json source;
  if (transfer_from) {
    if (spec.transfers.empty()) throw UsageError("--transfer-from given, but the spec has no 'transfers'");
    source = load_json_file(*transfer_from);
    if (!source.is_object() || !source.contains("final_parameters") || !source.contains("incumbent")) {
      throw UsageError("--transfer-from " + *transfer_from + ": not a diagnosis report (no 'incumbent' / 'final_parameters')");
    }
  }
  ensure_directory(a.out);
  CachedEngine cache(a.db);
  DiagnosisOptions options;
  options.threads = a.threads;
  if (transfer_from) options.transfer_source = &source;
  // One line per stage, redrawn as the stage goes on: its runs, the time left in it, the time so far.
  bool line_open = false;
  options.progress = [&line_open](const DiagnosisProgress& pr) {
    const MpiFarmEvaluator* farm = mpi_farm();  // under mpirun: the worker ranks busy and idle
    if (pr.stage_start && line_open) std::cerr << "\n";
    std::cerr << "\r[" << pr.stage << "] " << pr.message << " (" << pr.evaluations << " evaluations, " << pr.cached << " cached"
              << (pr.stage_runs_planned > 0
                      ? "; stage runs " + std::to_string(pr.stage_runs_done) + "/" + std::to_string(pr.stage_runs_planned)
                      : std::string())
              << "; est. time left in stage " << duration_text(pr.stage_seconds_left) << ", elapsed " << duration_text(pr.elapsed_s)
              << (farm ? "; " + farm_status_text(farm->status()) : std::string()) << ")   " << std::flush;
    line_open = true;
  };
  DiagnosisReport report = diagnose(spec, cache.evaluator(), options);
  if (line_open) std::cerr << "\n";
  json plot_files = json::object();
  const json written = write_diagnosis_plots(report, a.out);  // kept: items() refers into it
  for (const auto& [name, file] : written.items()) {
    plot_files[name] = std::filesystem::path(file.get<std::string>()).filename().string();
  }
  const std::string path = write_diagnosis_result(to_json(report), plot_files, a.out);
  const std::string md_path = (std::filesystem::path(a.out) / "report.md").string();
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
