// regocal readout POSITIONS.txt|RESULT.json [--set readout.field=value ...] [--out DIR]
// Reads a heap with the project's angle operators: a text file of particles (columns x y z radius
// in metres, an optional header line; e.g. LIGGGHTS' final_positions.txt) or a repose result.json
// (its compact `heap`), so a heap from any engine is read exactly like our own.
#include <fstream>
#include <iostream>
#include <sstream>

#include "engine/readout/heap_output.hpp"
#include "engine/readout/repose_angle.hpp"
#include "service/cli/command.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {
namespace {

HeapParticles read_positions(const std::string& path) {
  HeapParticles h;
  if (path.size() > 5 && path.substr(path.size() - 5) == ".json") {
    json r = load_json_file(path);
    if (!r.contains("heap")) throw std::runtime_error(path + ": no `heap` field (not a repose result)");
    const json& heap = r["heap"];
    h.x_m = heap.at("x_m").get<std::vector<double>>();
    h.y_m = heap.at("y_m").get<std::vector<double>>();
    h.z_m = heap.at("z_m").get<std::vector<double>>();
    h.radius_m = heap.at("radius_m").get<std::vector<double>>();
    return h;
  }
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    double x, y, z, r;
    if (!(ss >> x >> y >> z >> r)) {
      if (h.size() == 0 && line_no == 1) continue;  // header
      throw std::runtime_error(path + ":" + std::to_string(line_no) + ": expected 4 numbers (x y z radius)");
    }
    h.x_m.push_back(x), h.y_m.push_back(y), h.z_m.push_back(z), h.radius_m.push_back(r);
  }
  return h;
}

int readout(const Args& args) {
  ArgParser a(args);
  auto out = a.option("out");
  auto sets = a.options("set");
  auto pos = a.positionals();
  if (pos.size() != 1) throw UsageError("expected exactly one POSITIONS.txt or RESULT.json");
  json options = json::object();
  for (const auto& s : sets) apply_override(options, s);
  json readout_options = options.value("readout", json::object());
  FieldReader reader(readout_options, "readout", nullptr);
  ReposeReadoutOptions o = read_repose_readout_options(reader);
  reader.finish();
  for (auto it = options.begin(); it != options.end(); ++it)
    if (it.key() != "readout") throw ConfigError(it.key(), "unknown field; only readout.* can be set");
  HeapParticles heap = read_positions(pos[0]);
  ReposeReadout r = read_repose_angles(heap, o);
  json j = to_json(r);
  if (out) {
    ensure_directory(*out);
    write_json_file(*out + "/readout.json", j);
    write_heap_profile_csv(*out + "/heap_profile.csv", r);
    write_heap_svg(*out + "/heap_profile.svg", heap, r);
  }
  std::cout << j.dump(2) << "\n";
  return r.valid ? 0 : 1;
}

const Command command("readout", "readout POSITIONS.txt|RESULT.json [--set readout.field=value ...] [--out DIR]",
                      readout);

}  // namespace
}  // namespace regocal::cli
