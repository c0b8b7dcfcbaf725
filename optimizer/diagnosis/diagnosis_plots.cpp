#include "optimizer/diagnosis/diagnosis_plots.hpp"

#include <filesystem>

#include "engine/io/svg_plot.hpp"

namespace regocal {

json write_diagnosis_plots(const DiagnosisReport& r, const std::string& dir) {
  namespace fs = std::filesystem;
  HeatMap map;
  map.title = "whitened residuals z = (measured - simulated) / sigma_total";
  map.column_labels = {"base model", "with " + (r.selected.empty() ? std::string("no effect") : std::to_string(r.selected.size()) + " effect(s)")};
  map.value_label = "z";
  map.diverging = true;
  for (size_t i = 0; i < r.gap_map.entries.size(); ++i) {
    map.row_labels.push_back(r.gap_map.entries[i].name);
    double after = i < r.gap_map_after.entries.size() ? r.gap_map_after.entries[i].z : r.gap_map.entries[i].z;
    map.values.push_back({r.gap_map.entries[i].z, after});
  }
  std::string residual = (fs::path(dir) / "residual_map.svg").string();
  write_svg(map, residual);

  Plot p;
  p.title = "projected score test per effect (T_e; dashed: Bonferroni threshold is in the report)";
  p.x_label = "effect rank";
  p.y_label = "score T_e";
  PlotSeries s;
  s.label = "score";
  s.line = false;
  s.markers = true;
  PlotSeries k;
  k.label = "absorbed fraction x 10";
  k.line = false;
  k.markers = true;
  for (size_t i = 0; i < r.effects.size(); ++i) {
    s.x.push_back(static_cast<double>(i + 1));
    s.y.push_back(r.effects[i].score);
    k.x.push_back(static_cast<double>(i + 1));
    k.y.push_back(10.0 * r.effects[i].absorbed_fraction);
  }
  p.series = {s, k};
  std::string scores = (fs::path(dir) / "effect_scores.svg").string();
  write_svg(p, scores);
  return {{"residual_map", residual}, {"effect_scores", scores}};
}

std::string write_twin_plot(const TwinReport& r, const std::string& dir) {
  HeatMap map;
  map.title = "twin confusion (rows: hidden truth, columns: verdict)";
  map.row_labels = r.truth_labels;
  map.column_labels = r.verdict_labels;
  map.values = r.confusion;
  map.value_label = "twins";
  std::string path = (std::filesystem::path(dir) / "twin_confusion.svg").string();
  write_svg(map, path);
  return path;
}

}  // namespace regocal
