#pragma once
// SVG pictures of a calibration: misfit per DEM evaluation, measured vs simulated per target with
// error bars, and surrogate slices through the optimum with the DEM points.
#include <string>
#include <vector>

#include "optimizer/calibration.hpp"

namespace regocal {

// Writes misfit.svg, targets.svg and slice_<target>_<parameter>.svg into `dir` (which must exist);
// returns the file names written.
std::vector<std::string> write_calibration_plots(const CalibrationResult& result, const JobSpec& spec, const std::string& dir);

}  // namespace regocal
