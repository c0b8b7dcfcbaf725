#pragma once
// A one-parameter sweep: the same experiment config run at several values of one dotted field
// (and several seeds), every run through an Evaluator (so a run cache can serve repeats), with a
// CSV table and one SVG per angle read-out (mean and spread over seeds vs the parameter).
#include <string>
#include <vector>

#include "engine/evaluator/evaluator.hpp"

namespace regocal {

struct SweepSpec {
  json base_config;                   // --set overrides already applied
  std::string param;                  // dotted key, e.g. "pairs.lhs1-lhs1.sliding_friction"
  std::vector<json> values;           // parsed like --set values (numbers, booleans, strings)
  std::vector<long> seeds;            // empty = the config's own seed
  int jobs = 1;                       // concurrent runs; each gets threads / jobs threads
  int threads = 0;                    // total threads, 0 = all cores
  bool use_batch = false;             // hand all points to Evaluator::evaluate_batch instead (it splits threads)
  std::string out_dir;                // per-point folders (result.json + experiment files); "" = none
};

struct SweepPoint {
  json value;
  long seed = 0;
  json config;
  json result;         // empty when the run failed
  bool cached = false;
  std::string error;   // what() of the failure, "" on success
};

// The configs of every point (values x seeds), each validated (canonical_form) before any run:
// a bad value throws ConfigError naming the swept field.
std::vector<SweepPoint> plan_sweep(const SweepSpec& spec);
// Runs every point; a point that throws SimulationError keeps its message and the sweep goes on.
std::vector<SweepPoint> run_sweep(const SweepSpec& spec, Evaluator& evaluator, const RunContext& context);

// sweep.csv: value, seed, valid, every angle, heap height/radius, particles, steps, times, error.
void write_sweep_csv(const std::string& path, const SweepSpec& spec, const std::vector<SweepPoint>& points);
// <dir>/angle_<name>.svg per read-out angle: mean over seeds with the min-max spread as error
// bars, and every seed's point. Non-numeric values are plotted at their index.
void write_sweep_svgs(const std::string& dir, const SweepSpec& spec, const std::vector<SweepPoint>& points);

// "0.1,0.3,0.7" -> [0.1, 0.3, 0.7] (each item parsed as JSON when it can be, else a string).
std::vector<json> parse_value_list(const std::string& text);

}  // namespace regocal
