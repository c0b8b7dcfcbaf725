#pragma once
// The simulant resources of the HTTP API: what POST /v1/simulants stores, and the calibration job
// POST /v1/simulants/{name}/calibrations builds from a stored simulant's sheet.
#include <string>
#include <vector>

#include "db/measurement_store.hpp"
#include "db/simulant_store.hpp"
#include "engine/config/config_reader.hpp"

namespace regocal::http {

// The body of POST /v1/simulants, one of
//  - {"sheet": SHEET}: a simulant sheet (docs/new_simulant.md), checked as the CLI checks it
//    (errors at "sheet.<field>"); stored whole, its measurements also as measurement rows;
//  - {"name", "data", "source", "measurements": [{dataset, observable, conditions, value,
//    uncertainty, unit, source}]}: material data and measurements without a sheet (such a simulant
//    can be queried, not calibrated from its record).
struct SimulantRecord {
  std::string name;
  json data;
  std::string source;
  std::vector<Measurement> measurements;
};
SimulantRecord read_simulant_body(const json& body);

// The stored simulant's sheet, or HttpError 409 when it was stored without one.
json stored_sheet(const Simulant& s);

// The calibration job for a stored simulant; `body` {"fidelity": "quick" | "standard" (default
// quick), "budget": N (default the recipe's)}, errors naming the field.
json calibration_job_for_simulant(const Simulant& s, const json& body);

}  // namespace regocal::http
