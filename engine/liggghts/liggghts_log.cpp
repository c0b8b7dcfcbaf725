#include "engine/liggghts/liggghts_log.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "engine/core/errors.hpp"

namespace regocal {

namespace {

// The number after `key` in "REGOCAL ... key value key value ..."; `fallback` when absent.
double field(const std::vector<std::string>& w, const std::string& key, double fallback = 0) {
  for (std::size_t i = 0; i + 1 < w.size(); ++i)
    if (w[i] == key) return std::strtod(w[i + 1].c_str(), nullptr);
  return fallback;
}

std::vector<std::string> words(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> w;
  for (std::string s; in >> s;) w.push_back(s);
  return w;
}

}  // namespace

const LiggghtsStage* LiggghtsLog::stage(const std::string& name) const {
  for (const auto& s : stages)
    if (s.name == name) return &s;
  return nullptr;
}

bool liggghts_mpi_startup_failed(int exit_code, const std::vector<std::string>& output_tail, const LiggghtsLog& log) {
  if (exit_code == 0 || log.inserted >= 0 || !log.stages.empty()) return false;
  for (const auto& line : output_tail) {
    if (line.find("MPI_Init") != std::string::npos || line.find("ompi_rte_init") != std::string::npos ||
        line.find("orte_init") != std::string::npos) {
      return true;
    }
  }
  return false;
}

void LiggghtsLog::read_line(const std::string& line, double wall_s) {
  if (line.rfind("ERROR", 0) == 0) errors.push_back(line);
  const std::vector<std::string> w = words(line);
  if (w.size() >= 12 && w[0] == "Loop" && w[1] == "time" && w[2] == "of") {
    // Loop time of T on N procs for S steps with A atoms
    loop_s += std::strtod(w[3].c_str(), nullptr);
    particle_steps += std::strtod(w[8].c_str(), nullptr) * std::strtod(w[11].c_str(), nullptr);
    return;
  }
  if (w.size() < 2 || w[0] != "REGOCAL") return;
  if (w[1] == "inserted" && w.size() >= 3) inserted = std::lround(std::strtod(w[2].c_str(), nullptr));
  if (w[1] == "column") {
    column_atoms = std::lround(field(w, "atoms", -1));
    column_top_m = field(w, "top_m");
  }
  if (w[1] == "begin" && w.size() >= 3) {
    LiggghtsStage s;
    s.name = w[2];
    s.begin_time_s = field(w, "time_s");
    s.begin_step = std::lround(field(w, "step"));
    s.begin_wall_s = wall_s;
    stages.push_back(s);
  }
  if (w[1] == "end" && w.size() >= 3) {
    for (auto& s : stages) {
      if (s.name != w[2]) continue;
      s.ended = true;
      s.met = field(w, "met") == 1;
      s.end_time_s = field(w, "time_s");
      s.end_step = std::lround(field(w, "step"));
      s.value = field(w, "value");
      s.rim_m = field(w, "rim_m");
      s.end_wall_s = wall_s;
    }
  }
  if (w[1] == "final") {
    final_atoms = std::lround(field(w, "atoms", -1));
    final_time_s = field(w, "time_s");
    final_step = std::lround(field(w, "step"));
    final_ke_J = field(w, "keatom_J");
  }
}

LiggghtsDump read_liggghts_dump(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw SimulationError("LIGGGHTS wrote no final dump '" + path + "'");
  LiggghtsDump d;
  std::string line;
  bool atoms = false;
  while (std::getline(in, line)) {
    if (line.rfind("ITEM: ATOMS", 0) == 0) {
      if (line.find("id x y z radius vx vy vz") == std::string::npos) {
        throw SimulationError("'" + path + "': expected columns 'id x y z radius vx vy vz', got '" + line + "'");
      }
      atoms = true;
      continue;
    }
    if (!atoms || line.empty()) continue;
    std::istringstream row(line);
    long id = 0;
    double x, y, z, r, vx, vy, vz;
    if (!(row >> id >> x >> y >> z >> r >> vx >> vy >> vz)) throw SimulationError("'" + path + "': unreadable row '" + line + "' (a non-finite value is a numerical blow-up)");
    d.heap.x_m.push_back(x);
    d.heap.y_m.push_back(y);
    d.heap.z_m.push_back(z);
    d.heap.radius_m.push_back(r);
    const double v = std::sqrt(vx * vx + vy * vy + vz * vz);
    d.finite = d.finite && std::isfinite(x) && std::isfinite(y) && std::isfinite(z) && std::isfinite(v);
    if (std::isfinite(v)) d.max_speed_m_s = std::max(d.max_speed_m_s, v);
  }
  if (!atoms) throw SimulationError("'" + path + "' holds no 'ITEM: ATOMS' section");
  return d;
}

}  // namespace regocal
