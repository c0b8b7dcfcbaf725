#include "engine/liggghts/liggghts_evaluator.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "engine/core/version.hpp"
#include "engine/evaluator/concurrency.hpp"
#include "engine/evaluator/replicates.hpp"
#include "engine/experiments/repose_config.hpp"
#include "engine/io/particle_output.hpp"
#include "engine/liggghts/liggghts_deck.hpp"
#include "engine/liggghts/liggghts_log.hpp"
#include "engine/liggghts/liggghts_process.hpp"
#include "engine/readout/heap_output.hpp"

namespace fs = std::filesystem;

namespace regocal {

namespace {

constexpr int kMaxRanks = 256;
const char* const kTubeFile = "tube.stl";
const char* const kDumpFile = "final_dump.txt";
const char* const kDeckFile = "in.repose";
const char* const kLogFile = "log.liggghts";

// The experiment's own fields: the canonical form without what the backend adds.
json experiment_fields(const json& config) {
  json c = config;
  for (const char* k : {"engine", "liggghts", "engine_version"}) c.erase(k);
  return c;
}

int ranks_of(const json& config) {
  json section = config.contains("liggghts") ? config["liggghts"] : json::object();
  if (!section.is_object()) throw ConfigError("liggghts", "must be an object {\"ranks\": N}");
  FieldReader reader(section, "liggghts", nullptr);
  const int ranks = static_cast<int>(reader.integer("ranks", 1, kMaxRanks, 1));
  if (section.contains("version")) reader.text("version");  // a canonical form read back in
  reader.finish();
  return ranks;
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out) throw SimulationError("cannot write '" + path.string() + "'");
}

// The run's working directory: under the run's output directory when it has one (the deck, the
// mesh, LIGGGHTS' log and dump are then kept with the run's files), else a scratch one removed after.
struct WorkDir {
  fs::path path;
  bool scratch = false;
  explicit WorkDir(const std::string& output_dir) {
    if (!output_dir.empty()) {
      path = fs::path(output_dir) / "liggghts";
      fs::create_directories(path);
      return;
    }
    std::string pattern = (fs::temp_directory_path() / "regocal-liggghts-XXXXXX").string();
    if (!mkdtemp(pattern.data())) throw SimulationError("cannot create a scratch directory for LIGGGHTS");
    path = pattern;
    scratch = true;
  }
  ~WorkDir() {
    std::error_code ec;
    if (scratch) fs::remove_all(path, ec);
  }
};

// Progress: the stage shares of the embedded engine's repose run (fill 0-0.25, lift 0.25-0.75,
// rest 0.75-1), within a stage by simulated time over the stage's cap.
struct ProgressReader {
  const ReposeConfig& c;
  const RunContext& ctx;
  std::string stage = "fill";
  double stage_begin_s = 0;
  void line(const std::string& l, const LiggghtsLog& log) {
    if (!ctx.progress) return;
    if (!log.stages.empty() && log.stages.back().name != stage) {
      stage = log.stages.back().name;
      stage_begin_s = log.stages.back().begin_time_s;
    }
    // thermo rows (liggghts_deck.cpp): step time atoms keatom heaptop cpu
    double t = 0, ke = 0, top = 0;
    long step = 0, atoms = 0;
    if (std::sscanf(l.c_str(), " %ld %lf %ld %lf %lf", &step, &t, &atoms, &ke, &top) != 5) return;
    const double cap = stage == "fill" ? c.fill_max_time_s : stage == "lift" ? c.lift_max_time_s : c.rest_max_time_s;
    const double begin = stage == "fill" ? 0.0 : stage == "lift" ? 0.25 : 0.75;
    const double share = stage == "lift" ? 0.5 : 0.25;
    const double within = std::clamp((t - stage_begin_s) / cap, 0.0, 1.0);
    char message[160];
    std::snprintf(message, sizeof message, "liggghts %s: t %.3f s, step %ld, %ld grains, KE/grain %.2e J, top %.4f m",
                  stage.c_str(), t, step, atoms, ke, top);
    ctx.progress(Progress{stage, begin + share * within, message});
  }
};

ReposeMeasures measures_of(const ReposeConfig& c, const LiggghtsLog& log, std::size_t kept) {
  ReposeMeasures m;
  const double r = c.setup.particles.sizes.max_radius_m();
  m.column_particles = static_cast<std::size_t>(std::max(0L, log.column_atoms));
  m.particles_struck = static_cast<std::size_t>(std::max(0L, log.inserted - log.column_atoms));
  m.particles_lost = m.column_particles > kept ? m.column_particles - kept : 0;
  m.column_top_m = log.column_top_m;
  m.column_solid_m3 = m.column_particles * 4.0 / 3.0 * M_PI * r * r * r;
  const LiggghtsStage* lift = log.stage("lift");
  m.lift_height_m = lift ? lift->rim_m : 0;
  for (const auto& s : log.stages) {
    const bool is_lift = s.name == "lift";
    m.stages.push_back({{"name", s.name},
                        {"simulated_s", s.end_time_s - s.begin_time_s},
                        {"steps", s.end_step - s.begin_step},
                        {"criterion_value", s.value},
                        {"criterion_threshold", is_lift ? c.lift_clearance_m : s.name == "fill" ? c.fill_ke_J : c.rest_ke_J},
                        {"criterion_met", s.met},
                        {"wall_s", s.end_wall_s - s.begin_wall_s}});
  }
  m.steps = log.final_step;
  m.simulated_s = log.final_time_s;
  m.time_step_s = c.setup.settings.time_step_s;
  m.kinetic_energy_per_particle_J = log.final_ke_J;
  return m;
}

std::string tail_text(const std::vector<std::string>& tail, std::size_t lines) {
  std::string s;
  for (std::size_t i = tail.size() > lines ? tail.size() - lines : 0; i < tail.size(); ++i) s += "\n  " + tail[i];
  return s;
}

// Stops the run with a message when LIGGGHTS failed, or what it left is not a heap to read.
// `launches`: how often it was launched (more than once only after Open MPI start-up failures).
void check_run(const ReposeConfig& c, const ProcessOutcome& o, const LiggghtsLog& log, const std::string& command, int launches) {
  if (o.cancelled) throw SimulationError("cancelled (LIGGGHTS stopped)");
  if (o.exit_code != 0 || log.final_atoms < 0 || !log.errors.empty()) {
    const std::string tries = launches > 1 ? ", launch " + std::to_string(launches) + ": the earlier ones failed in Open MPI's start-up" : "";
    throw SimulationError("LIGGGHTS failed (exit " + std::to_string(o.exit_code) + ", '" + command + "'" + tries + "); its last lines:" +
                          tail_text(o.tail, 12));
  }
  if (log.inserted != c.setup.particles.count) {
    throw SimulationError("LIGGGHTS inserted " + std::to_string(log.inserted) + " of particles.count = " +
                          std::to_string(c.setup.particles.count) + " particles (the insertion region is too full)");
  }
  const LiggghtsStage* lift = log.stage("lift");
  if (!lift || !lift->met) {
    throw SimulationError("lift: the cylinder did not clear the heap within lift.max_time_s = " +
                          std::to_string(c.lift_max_time_s) + " s (LIGGGHTS run)");
  }
}

json run_single(const json& config, const RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  const json canonical = liggghts_canonical_form(config);
  const ReposeConfig c = read_repose_config(experiment_fields(canonical), nullptr);
  const int ranks = ranks_of(canonical);
  const LiggghtsInstall& install = liggghts_install();
  WorkDir dir(ctx.output_dir);
  const LiggghtsDeck deck = write_liggghts_repose_deck(c, kTubeFile, kDumpFile);
  write_text(dir.path / kDeckFile, deck.input);
  write_text(dir.path / kTubeFile, deck.tube_stl);
  const std::vector<std::string> argv = liggghts_command(install, ranks, kDeckFile, kLogFile);
  std::string command;
  for (const auto& a : argv) command += (command.empty() ? "" : " ") + a;

  LiggghtsLog log;
  ProcessOutcome outcome;
  // A launch that failed in Open MPI's start-up computed nothing: launched again, up to kLaunches
  // times in all, a second apart (liggghts_log.hpp, liggghts_mpi_startup_failed).
  constexpr int kLaunches = 3;
  int launch = 1;
  for (;; ++launch) {
    log = LiggghtsLog{};
    ProgressReader progress{c, ctx};
    outcome = run_process(argv, dir.path.string(), [&](const std::string& l) {
      log.read_line(l, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      progress.line(l, log);
    }, ctx.cancel);
    if (outcome.cancelled || launch == kLaunches || !liggghts_mpi_startup_failed(outcome.exit_code, outcome.tail, log)) break;
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  check_run(c, outcome, log, command, launch);
  const LiggghtsDump dump = read_liggghts_dump((dir.path / kDumpFile).string());
  if (!dump.finite || dump.max_speed_m_s > c.setup.settings.max_speed_m_s) {
    throw BlowUpError("LIGGGHTS run ended with " + std::string(dump.finite ? "a particle at " + std::to_string(dump.max_speed_m_s) + " m/s > safety.max_speed_m_s" : "a non-finite position or velocity") + " (numerical blow-up)");
  }
  const ReposeReadout ro = read_repose_angles(dump.heap, c.readout);
  json result = repose_result_json(c, measures_of(c, log, dump.heap.size()), dump.heap, ro);
  if (!ctx.output_dir.empty()) {
    write_heap_profile_csv(ctx.output_dir + "/heap_profile.csv", ro);
    write_heap_svg(ctx.output_dir + "/heap_profile.svg", dump.heap, ro);
    Particles p;
    for (std::size_t i = 0; i < dump.heap.size(); ++i) {
      p.add({dump.heap.x_m[i], dump.heap.y_m[i], dump.heap.z_m[i]}, dump.heap.radius_m[i], c.setup.particles.material,
            c.setup.particles.density_kg_m3);
    }
    if (c.setup.output.csv) write_particles_csv(ctx.output_dir + "/particles.csv", p);
    if (c.setup.output.vtk) write_particles_vtk(ctx.output_dir + "/particles.vtk", p);
  }
  result["engine"] = "liggghts";
  result["engine_version"] = kEngineVersion;
  result["experiment"] = "repose";
  result["liggghts"] = {{"version", install.version},
                        {"ranks", ranks},
                        {"seed", deck.seed},
                        {"command", command},
                        {"loop_s", log.loop_s},
                        {"particle_steps", log.particle_steps},
                        {"particle_steps_per_s", log.loop_s > 0 ? log.particle_steps / log.loop_s : 0.0}};
  result["threads"] = ranks;
  result["wall_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace

bool names_liggghts(const json& config) {
  if (!config.is_object()) return false;
  auto it = config.find("engine");
  return it != config.end() && it->is_string() && it->get<std::string>() == "liggghts";
}

json liggghts_canonical_form(const json& config) {
  const std::string experiment = config.value("experiment", "");
  if (experiment != "repose") {
    throw ConfigError("engine", "\"liggghts\" runs the repose experiment only (this config's experiment is '" +
                                    experiment + "'); allowed for it: \"regocal\"");
  }
  const int ranks = ranks_of(config);
  json resolved;
  const ReposeConfig c = read_repose_config(experiment_fields(config), &resolved);
  require_liggghts_can_express(c);
  resolved["experiment"] = experiment;
  resolved["engine_version"] = kEngineVersion;
  resolved["engine"] = "liggghts";
  resolved["liggghts"] = {{"ranks", ranks}, {"version", liggghts_install().version}};
  return resolved;
}

Evaluation LiggghtsEvaluator::evaluate(const json& config, const RunContext& context) {
  if (has_replicates(config)) return evaluate_batch({config}, context).front();
  Evaluation e;
  e.result = run_with_blow_up_retries(config, context, run_single);
  return e;
}

std::vector<Evaluation> LiggghtsEvaluator::evaluate_batch(const std::vector<json>& configs, const RunContext& context) {
  return evaluate_with_replicates(configs, context, [this](const std::vector<json>& singles, const RunContext& c) {
    return evaluate_side_by_side(singles, c, [this](const json& config, const RunContext& mine) { return evaluate(config, mine); });
  });
}

}  // namespace regocal
