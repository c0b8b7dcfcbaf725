#pragma once
// Minimal SVG line/scatter plots for results a person would rather look at than read: heap
// profiles with fitted lines, sweeps, misfit histories, measured-vs-simulated with error bars.
// Plain SVG text, no library: the pictures open in any browser.
#include <string>
#include <vector>

namespace regocal {

struct PlotSeries {
  std::string label;
  std::vector<double> x, y;
  std::vector<double> y_error;  // optional, same length as y: drawn as error bars
  std::string color = "";       // empty = next colour of the palette
  bool line = true;             // connect points
  bool markers = false;         // draw a circle at every point
  bool dashed = false;
};

struct Plot {
  std::string title;
  std::string x_label, y_label;
  std::vector<PlotSeries> series;
  bool log_x = false, log_y = false;
  bool equal_aspect = false;  // same scale on both axes (heap profiles: the angle is visible)
  int width_px = 720, height_px = 480;
};

// Renders to an SVG document string; empty series and NaN points are skipped.
std::string render_svg(const Plot& plot);
// Renders and writes; throws std::runtime_error naming the path when it cannot be written.
void write_svg(const Plot& plot, const std::string& path);

// A labelled matrix as coloured cells (confusion matrices, residual maps), values printed in cells.
struct HeatMap {
  std::string title;
  std::vector<std::string> row_labels, column_labels;
  std::vector<std::vector<double>> values;  // [row][column]
  std::string value_label;
  bool diverging = false;  // blue-white-red around 0 (residuals) instead of white-to-blue
};
std::string render_svg(const HeatMap& map);
void write_svg(const HeatMap& map, const std::string& path);

// Writes a text file, throwing std::runtime_error naming the path on failure (shared by all writers).
void write_text_file(const std::string& path, const std::string& content);

}  // namespace regocal
