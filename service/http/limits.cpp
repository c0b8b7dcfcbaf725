#include "service/http/limits.hpp"

#include <functional>
#include <sstream>

#include "engine/evaluator/replicates.hpp"

namespace regocal::http {

namespace {

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// Every "max_time_s" leaf with its dotted path (stage caps: fill, lift, rest, settle, ...).
void stage_caps(const json& j, const std::string& path, std::vector<std::pair<std::string, double>>& out) {
  if (!j.is_object()) return;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string p = path.empty() ? it.key() : path + "." + it.key();
    if (it.key() == "max_time_s" && it.value().is_number()) out.push_back({p, it.value().get<double>()});
    else stage_caps(it.value(), p, out);
  }
}

double slide_time_s(const json& c) {
  if (!c.contains("slide") || !c.contains("disc")) return 0.0;
  const json& d = c["slide"];
  const json& s = c["disc"];
  if (!d.is_object() || !s.is_object() || !d.contains("distance_m") || !s.contains("sliding_speed_m_s")) return 0.0;
  if (!d["distance_m"].is_number() || !s["sliding_speed_m_s"].is_number()) return 0.0;
  double v = s["sliding_speed_m_s"].get<double>();
  return v > 0 ? d["distance_m"].get<double>() / v : 0.0;
}

}  // namespace

double simulated_time_bound_s(const json& canonical) {
  std::vector<std::pair<std::string, double>> caps;
  stage_caps(canonical, "", caps);
  double t = slide_time_s(canonical);
  for (const auto& c : caps) t += c.second;
  return t;
}

EvaluationCost evaluation_cost(const json& config) {
  EvaluationCost c;
  if (has_replicates(config)) {
    std::vector<json> singles = expand_replicates(config);
    c.seeds = static_cast<int>(singles.size());
    c.run = estimate_run_cost(singles.front());  // the seeds differ in nothing that sets the cost
  } else {
    c.run = estimate_run_cost(config);
  }
  return c;
}

namespace {

// Particles x steps over the limit: name the factor that is further above its share of the limit
// (the particles against max_particles, the steps against the rest), so the fix is obvious.
void check_particle_steps(const EvaluationCost& c, const RequestLimits& limits, const std::string& prefix) {
  const double work = c.particle_steps();
  if (work <= limits.max_particle_steps) return;
  const RunCost& r = c.run;
  const double steps_share = limits.max_particle_steps / static_cast<double>(limits.max_particles);
  const bool particles_drive = static_cast<double>(r.particles) / static_cast<double>(limits.max_particles) > r.max_steps() / steps_share;
  const std::string field = particles_drive ? r.particles_field : "particles.size_distribution";
  throw ConfigError(prefix + field,
                    "the run is estimated at " + fmt(work) + " particle-steps (" + std::to_string(r.particles) + " particles x " +
                        fmt(r.max_steps()) + " steps of " + fmt(r.time_step_s) + " s, the Rayleigh step of the smallest grain times "
                        "time.step_fraction, over up to " + fmt(r.max_simulated_s) + " s simulated" +
                        (c.seeds > 1 ? ", x " + std::to_string(c.seeds) + " replicate seeds" : std::string()) +
                        "); this server allows at most " + fmt(limits.max_particle_steps) + " particle-steps per evaluation" +
                        (particles_drive ? ": fewer particles" : ": larger or softer grains (a longer time step) or shorter stages") +
                        " would fit");
}

}  // namespace

void check_evaluation_limits(const json& canonical, const RequestLimits& limits, const std::string& prefix) {
  const EvaluationCost cost = evaluation_cost(canonical);
  if (cost.run.particles > limits.max_particles) {
    throw ConfigError(prefix + cost.run.particles_field,
                      "gives " + std::to_string(cost.run.particles) + " particles" +
                          (cost.run.particles_field == "particles.count" ? std::string() : " (computed from the geometry, as the setup will)") +
                          "; this server allows at most " + std::to_string(limits.max_particles) + " particles per evaluation");
  }
  std::vector<std::pair<std::string, double>> caps;
  stage_caps(canonical, "", caps);
  const double slide = slide_time_s(canonical);
  double total = slide;
  std::string largest = slide > 0 ? "slide.distance_m" : "";
  double largest_v = slide;
  for (const auto& [path, v] : caps) {
    total += v;
    if (v > largest_v) {
      largest_v = v;
      largest = path;
    }
  }
  // A replicate config runs every seed of its set: S times the simulated time of one.
  if (canonical.contains("replicates") && canonical["replicates"].contains("seeds"))
    total *= static_cast<double>(canonical["replicates"]["seeds"].size());
  if (total > limits.max_simulated_time_s) {
    // Name the stage that contributes most: lowering it is the obvious fix.
    throw ConfigError(prefix + (largest.empty() ? std::string("max_time_s") : largest),
                      "the run may simulate up to " + fmt(total) + " s (sum of the stage caps); this server allows at most " +
                          fmt(limits.max_simulated_time_s) + " s of simulated time per evaluation");
  }
  check_particle_steps(cost, limits, prefix);
}

}  // namespace regocal::http
