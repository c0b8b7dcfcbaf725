#pragma once
// SVGs of a diagnosis (engine/io/svg_plot.hpp): residual map before/after, effect scores, twin confusion.
#include <string>

#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/twin.hpp"

namespace regocal {

// Writes residual_map.svg and effect_scores.svg into `dir`; returns {name: path}.
json write_diagnosis_plots(const DiagnosisReport& report, const std::string& dir);
// Writes twin_confusion.svg into `dir`; returns its path.
std::string write_twin_plot(const TwinReport& report, const std::string& dir);

}  // namespace regocal
