#pragma once
// A simulant sheet (configs/simulants/*.json; the format is documented in docs/new_simulant.md):
// a simulant's material data, the lab tests it went through with their conditions, and the
// measurements taken, each with its value and spread, unit, read-out operator and source.
//
// The sheet is checked against the recipe (configs/simulant_jobs.json, compiled in): a test or an
// operator the engine cannot reproduce is refused with the list of those it can, a measurement's
// unit must be its operator's, and every error names the field ("measurements[2].operator").
#include <map>
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"

namespace regocal {

inline constexpr const char* kSimulantSheetFormat = "regocal-simulant-sheet/1";

struct SheetMeasurement {
  std::string name, test, op, unit, source;
  double value = 0.0;
  // The spread of one reading: the given sigma, the sample sd of the replicates, or the half-width
  // of a range (value = its middle).
  double sd = 0.0;
  int replicates = 0;        // readings behind `value` (0 = one value with a given sigma or a range)
  std::string sigma_from;    // "given", "replicates", "range"
  std::string run;           // operator mass_change: the run ("R30")
  std::string run_from, run_to;  // operator mass_change_between_runs: two consecutive runs
};

struct SheetTest {
  json conditions = json::object();             // condition name -> value (numbers in SI, material names)
  std::map<std::string, double> run_distances_m;  // pin_on_disc: run label -> sliding distance
  std::vector<std::string> runs;                  // the run labels in the engine's order
  std::string source;
};

struct SimulantSheet {
  std::string name;
  std::string source_document;
  std::map<std::string, double> material;  // the material fields the sheet gives (nulls left out)
  std::map<std::string, SheetTest> tests;
  std::vector<SheetMeasurement> measurements;
};

// The recipe (configs/simulant_jobs.json) compiled into the binary.
const json& simulant_recipe();

// Throws ConfigError naming the field for anything the format or the engine does not allow.
SimulantSheet parse_simulant_sheet(const json& sheet, const json& recipe = simulant_recipe());

}  // namespace regocal
