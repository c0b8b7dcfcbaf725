// regocal simulate CONFIG.json [--set dotted.key=value ...] [--threads N] --out DIR
#include <iostream>
#include <unistd.h>

#include "engine/evaluator/evaluator.hpp"
#include "service/cli/command.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {
namespace {

struct SimulateArgs {
  std::string config_path, out;
  std::vector<std::string> sets;  // dotted.key=value overrides, in order
  int threads = 0;
};

SimulateArgs read_simulate_args(const Args& args) {
  ArgParser a(args);
  auto out_dir = a.option("out");
  SimulateArgs r;
  r.sets = a.options("set");
  r.threads = a.threads();
  r.config_path = a.single_positional("CONFIG.json");
  r.out = required(out_dir, "--out DIR is required");
  return r;
}

int simulate(const Args& args) {
  const SimulateArgs r = read_simulate_args(args);
  const std::string& out = r.out;
  json config = load_json_file(r.config_path);
  for (const auto& s : r.sets) apply_override(config, s);
  canonical_run_form(config);  // validate before creating anything
  ensure_directory(out);
  RunContext ctx;
  ctx.threads = r.threads;
  ctx.output_dir = out;
  ctx.progress = terminal_progress();
  EngineEvaluator engine;
  Evaluation e = engine.evaluate(config, ctx);
  if (isatty(STDERR_FILENO)) std::cerr << "\n";
  write_json_file(out + "/result.json", e.result);
  write_json_file(out + "/config.resolved.json", canonical_run_form(config));
  std::cout << e.result.dump(2) << "\n";
  return 0;
}

const Command command("simulate", "simulate CONFIG.json [--set dotted.key=value ...] [--threads N] --out DIR", simulate);

}  // namespace
}  // namespace regocal::cli
