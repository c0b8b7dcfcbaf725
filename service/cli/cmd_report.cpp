// regocal report DIAGNOSIS.json [--out FILE]
// Renders a diagnosis result (diagnosis.json of `regocal diagnose`, or the `result` object of
// GET /v1/diagnoses/{id}) as the Markdown report `diagnose` writes beside it (report.md).
#include <iostream>

#include "engine/io/svg_plot.hpp"

#include "optimizer/diagnosis/diagnosis_markdown.hpp"
#include "service/cli/command.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {
namespace {

int report(const Args& args) {
  ArgParser a(args);
  auto out = a.option("out");
  auto pos = a.positionals();
  if (pos.size() != 1) throw UsageError("expected exactly one DIAGNOSIS.json");
  const json j = load_json_file(pos[0]);
  std::string md;
  try {
    md = diagnosis_markdown(j);
  } catch (const json::exception& e) {
    throw ConfigError("", pos[0] + " is not a diagnosis result (" + e.what() + ")");
  }
  if (out)
    write_text_file(*out, md);
  else
    std::cout << md;
  return 0;
}

const Command command("report", "report DIAGNOSIS.json [--out FILE]", report);

}  // namespace
}  // namespace regocal::cli
