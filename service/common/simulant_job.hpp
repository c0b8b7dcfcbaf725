#pragma once
// From a simulant sheet to a job: the calibration job (`regocal calibrate --simulant`, POST
// /v1/simulants/{name}/calibrations) or the diagnosis spec (`regocal diagnose --simulant`), built
// by the recipe of configs/simulant_jobs.json:
//  - targets: the sheet's measurements the purpose reads (a calibration reads the heap angles, the
//    steady friction and one wear target; a diagnosis every measurement), each with its operator's
//    result field, its value, and sigma = the one-reading spread (calibration) or the spread of the
//    replicates' mean (diagnosis);
//  - experiments: those the targets need, as {"config_ref": NAME} of the shipped library, with the
//    sheet's densities, elastic data and test conditions under "fixed";
//  - parameters: those the targets determine (the recipe's determined_by / min_targets); the rest
//    are held at the experiment config's value, listed under "held_parameters" with the reason;
//  - "_built_from_sheet": what came from where, which measurements were left out and why (a
//    comment key: the job parser skips it, a reader and the result keep it).
// The job is plain JSON: written beside the result, it can be read, edited and rerun as it is.
#include <string>

#include "service/common/simulant_sheet.hpp"

namespace regocal {

// `fidelity`: a key of the recipe's calibration.fidelities ("quick", "standard"); ConfigError
// "fidelity" otherwise, and ConfigError naming the sheet field a needed value is missing from.
json calibration_job_from_sheet(const SimulantSheet& sheet, const std::string& fidelity, const json& recipe = simulant_recipe());

json diagnosis_spec_from_sheet(const SimulantSheet& sheet, const json& recipe = simulant_recipe());

// The fidelities a calibration from a sheet can use, e.g. {"quick", "standard"}.
std::vector<std::string> sheet_fidelities(const json& recipe = simulant_recipe());

}  // namespace regocal
