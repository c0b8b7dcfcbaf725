// regocal design [--coefficients stylised|engine] [--magnitude SIGMA] [--out DIR]
// Which single lab measurement would raise the diagnosis's recall most (optimizer/diagnosis/
// twin_design.hpp): the recall ceiling of every library effect on the twin design, then with each
// candidate measurement added, ranked. Writes DIR/design.json (default ./design) and prints the table.
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <iostream>

#include "optimizer/diagnosis/twin_design.hpp"
#include "service/cli/command.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage = "design [--coefficients stylised|engine] [--magnitude SIGMA] [--out DIR]";

void print_row(const DesignRow& row, bool with_gain) {
  std::cout << std::fixed << std::setprecision(3) << "  " << std::setw(42) << std::left << row.name << " mean recall ceiling "
            << row.mean_recall_ceiling;
  if (with_gain) std::cout << " (" << std::showpos << row.gain << std::noshowpos << ")";
  std::cout << "\n    ";
  for (const auto& e : row.effects) std::cout << e.effect << " " << std::setprecision(2) << e.recall_ceiling << "  ";
  std::cout << "\n";
}

int design_command(const Args& args) {
  ArgParser p(args);
  const std::string coefficients = coefficients_option(p);
  const double magnitude = p.number_option("magnitude", 2.0, 0.01, 20.0, "sigma");
  const std::string out = p.option("out").value_or("design");
  if (!p.positionals().empty()) throw UsageError("design takes no positional arguments");
  std::cerr << "design: recall ceilings of 7 effects on the current design and " << candidate_measurements().size()
            << " candidates (reduced model, " << coefficients << " coefficients, " << magnitude << " sigma)...\n";
  const DesignRanking r = rank_measurements(coefficients, magnitude);
  ensure_directory(out);
  const std::string path = (std::filesystem::path(out) / "design.json").string();
  write_json_file(path, to_json(r));
  std::cout << "recall ceilings at " << magnitude << " sigma (delta BIC >= 6), " << coefficients << " coefficients:\n";
  print_row(r.baseline, false);
  std::cout << "ranked by the mean recall ceiling with one measurement added:\n";
  for (const auto& c : r.candidates) print_row(c, true);
  std::cout << "result: " << path << "\n";
  return 0;
}

const Command command("design", kUsage, design_command);

}  // namespace

}  // namespace regocal::cli
