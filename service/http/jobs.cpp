#include "service/http/jobs.hpp"

#include <chrono>
#include <filesystem>
#include <cmath>

#include "optimizer/calibration.hpp"
#include "optimizer/diagnosis/diagnosis.hpp"
#include "service/common/calibration_output.hpp"

namespace regocal::http {

JobKind job_kind(const json& spec) {
  if (spec.is_object() && spec.size() == 1 && spec.contains("simulation")) return JobKind::simulation;
  // The copied "simulant" lets GET /v1/jobs?simulant= style filters and the jobs table see it.
  // A transfer keeps a copy of its source diagnosis's report ("transfer_source", from "transfer_from").
  if (spec.is_object() && spec.contains("diagnosis") &&
      spec.size() == 1 + spec.count("simulant") + spec.count("transfer_from") + spec.count("transfer_source")) {
    return JobKind::diagnosis;
  }
  return JobKind::calibration;
}

json simulation_job_spec(const json& config) { return json{{"simulation", config}}; }

json diagnosis_job_spec(const json& spec) {
  json j = {{"diagnosis", spec}};
  if (spec.is_object() && spec.contains("simulant") && spec["simulant"].is_string()) j["simulant"] = spec["simulant"];
  return j;
}

JobSpec validate_calibration_spec(const json& body, const RequestLimits& limits) {
  if (!body.is_object()) throw ConfigError("", "the job spec must be a JSON object");
  if (body.contains("experiments") && body["experiments"].is_object()) {
    for (auto it = body["experiments"].begin(); it != body["experiments"].end(); ++it) {
      if (it.value().is_object() && it.value().contains("config_file")) {
        throw ConfigError("experiments." + it.key() + ".config_file",
                          "is not accepted over HTTP: put the experiment config inline instead");
      }
    }
  }
  // No base directory: every config is inline (checked above).
  JobSpec spec = parse_job_spec(body, "");
  if (spec.budget > limits.max_budget) {
    throw ConfigError("budget", "is " + std::to_string(spec.budget) + "; this server allows at most " +
                                    std::to_string(limits.max_budget) + " DEM evaluations per job");
  }
  // Each run experiment at the lower, middle and upper ends of every parameter range: a parameter
  // may set a size knob (particles.count), and these are monotone in it. Workers check every
  // evaluation again before running it.
  for (const auto& id : target_experiments(spec)) {
    for (double at : {0.0, 0.5, 1.0}) {
      std::vector<double> values;
      for (const auto& p : spec.parameters) {
        values.push_back(p.linear ? p.reference : from_unit(p, at));
      }
      json canonical;
      try {
        canonical = canonical_run_form(experiment_config(spec, id, values));
      } catch (const ConfigError& e) {
        // A parameter value at the end of its range breaks the config: anchor at the job's field.
        std::string msg = e.what();
        const std::string prefix = "field '" + e.field() + "': ";
        if (!e.field().empty() && msg.rfind(prefix, 0) == 0) msg = msg.substr(prefix.size());
        throw ConfigError("experiments." + id + (e.field().empty() ? "" : "." + e.field()),
                          msg + " (with the parameters at " + std::to_string(static_cast<int>(at * 100)) + "% of their ranges)");
      }
      check_evaluation_limits(canonical, limits, "experiments." + id + ".");
    }
  }
  return spec;
}

json validate_simulation_config(const json& config, const RequestLimits& limits) {
  if (!config.is_object()) throw ConfigError("", "the body must be an experiment config (a JSON object)");
  json canonical = canonical_run_form(config);
  check_evaluation_limits(canonical, limits);
  return canonical;
}

void validate_diagnosis_spec(const json& body, const RequestLimits& limits) {
  if (!body.is_object()) throw ConfigError("", "the diagnosis spec must be a JSON object");
  if (body.contains("job_file")) throw ConfigError("job_file", "is not accepted over HTTP: put the job inline as 'job'");
  if (!body.contains("job")) throw ConfigError("job", "is required (the calibration job of the base model, inline)");
  try {
    validate_calibration_spec(body["job"], limits);
  } catch (const ConfigError& e) {
    std::string msg = e.what();
    const std::string prefix = "field '" + e.field() + "': ";
    if (!e.field().empty() && msg.rfind(prefix, 0) == 0) msg = msg.substr(prefix.size());
    throw ConfigError("job" + (e.field().empty() ? std::string() : "." + e.field()), msg);
  }
  DiagnosisSpec spec = parse_diagnosis_spec(body, "");
  if (spec.refit_budget > limits.max_budget) {
    throw ConfigError("refit_budget", "is " + std::to_string(spec.refit_budget) + "; this server allows at most " +
                                          std::to_string(limits.max_budget) + " DEM evaluations per fit");
  }
}

namespace {

json finite_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

}  // namespace

json run_calibration_job(const Job& job, JobContext& context) {
  JobSpec spec = parse_job_spec(job.spec, "");
  CalibrationOptions options;
  options.threads = context.threads;
  // No cancel flag here: calibrate would hand it to the engine, which aborts the evaluation in
  // flight. The job's evaluator stops at the next evaluation boundary instead, so every finished
  // evaluation is kept in the cache.
  // Progress from the start, not from the end of the first batch (which may be minutes away).
  context.report({{"stage", "starting"},
                  {"evaluations_done", 0},
                  {"evaluations_budget", spec.budget},
                  {"evaluations_cached", 0},
                  {"evaluations_simulated", 0},
                  {"evaluations_failed", 0},
                  {"evaluations_in_flight", 0},
                  {"best_misfit", nullptr},
                  {"time_left_s", nullptr},
                  {"attempt", job.attempts}});
  options.progress = [&](const CalibrationProgress& p) {
    // Done means no time left, whatever the budget-based estimate says (a job that converged
    // early has budget left over).
    const json time_left = p.stage == "done" ? json(0.0) : p.seconds_left >= 0 ? json(p.seconds_left) : json(nullptr);
    context.report({{"stage", p.stage},
                    {"evaluations_done", p.evaluations},
                    {"evaluations_budget", p.budget},
                    {"evaluations_cached", p.cached},
                    {"evaluations_simulated", p.evaluations - p.cached - p.failed},
                    {"evaluations_failed", p.failed},
                    {"evaluations_in_flight", p.in_flight},
                    {"best_misfit", finite_or_null(p.best_misfit)},
                    {"time_left_s", time_left},
                    {"attempt", job.attempts}});
  };
  CalibrationResult result = calibrate(spec, context.evaluator, options);
  json out = to_json(result);
  // The SVG plots the CLI writes beside result.json, kept with the job (the plots need the
  // surrogates, which the JSON result does not hold): served by GET /v1/jobs/{id}/plots/{name}
  // and written out by `regocal submit --wait`.
  json svgs = json::object();
  json names = json::array();
  for (auto& [name, svg] : render_calibration_plots(result, spec)) {
    names.push_back(name);
    svgs[name] = std::move(svg);
  }
  out["plots"] = names;
  out[kPlotSvgsKey] = std::move(svgs);
  return out;
}

json run_simulation_job(const Job& job, JobContext& context) {
  const json& config = job.spec.at("simulation");
  RunContext rc;
  rc.threads = context.threads;
  // At most one progress write per second: the engine reports at every output interval.
  auto last = std::chrono::steady_clock::now() - std::chrono::seconds(10);
  rc.progress = [&](const Progress& p) {
    auto now = std::chrono::steady_clock::now();
    if (now - last < std::chrono::seconds(1) && p.fraction < 1.0) return;
    last = now;
    context.report({{"stage", p.stage}, {"fraction", p.fraction}, {"message", p.message}, {"attempt", job.attempts}});
  };
  Evaluation e = context.evaluator.evaluate(config, rc);
  return {{"key", e.key}, {"cached", e.cached}, {"result", e.result}};
}

json run_diagnosis_job(const Job& job, JobContext& context) {
  DiagnosisSpec spec = parse_diagnosis_spec(job.spec.at("diagnosis"), "");
  DiagnosisOptions options;
  options.threads = context.threads;
  if (job.spec.contains("transfer_source")) options.transfer_source = &job.spec.at("transfer_source");
  // As for calibrations: no cancel flag, the job's evaluator stops at the next evaluation boundary.
  options.progress = [&](const DiagnosisProgress& p) {
    context.report({{"stage", p.stage},
                    {"message", p.message},
                    {"evaluations_done", p.evaluations},
                    {"evaluations_cached", p.cached},
                    {"evaluations_simulated", p.evaluations - p.cached},
                    {"elapsed_s", p.elapsed_s},
                    {"stage_runs_done", p.stage_runs_done},
                    {"stage_runs_planned", p.stage_runs_planned},
                    {"stage_time_left_s", p.stage_seconds_left >= 0 ? json(p.stage_seconds_left) : json(nullptr)},
                    {"attempt", job.attempts}});
  };
  DiagnosisReport report = diagnose(spec, context.evaluator, options);
  json out = to_json(report);
  // As for calibrations: the plots `regocal diagnose` writes, kept with the job and served by
  // GET /v1/diagnoses/{id}/plots/{file}; "plots" maps each plot's name to its file name.
  json svgs = json::object();
  json files = json::object();
  for (auto& [file, svg] : render_diagnosis_plots(report)) {
    files[std::filesystem::path(file).stem().string()] = file;
    svgs[file] = std::move(svg);
  }
  out["plots"] = files;
  out[kPlotSvgsKey] = std::move(svgs);
  return out;
}

}  // namespace regocal::http
