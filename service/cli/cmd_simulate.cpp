// regocal simulate CONFIG.json [--set dotted.key=value ...] [--threads N] --out DIR
#include <iostream>
#include <unistd.h>

#include "engine/evaluator/evaluator.hpp"
#include "service/cli/command.hpp"
#include "service/common/run_output.hpp"

namespace regocal::cli {
namespace {

int simulate(const Args& args) {
  ArgParser a(args);
  auto out_dir = a.option("out");
  auto sets = a.options("set");
  const int threads = a.threads();
  const std::string config_path = a.single_positional("CONFIG.json");
  const std::string out = required(out_dir, "--out DIR is required");
  json config = load_json_file(config_path);
  for (const auto& s : sets) apply_override(config, s);
  canonical_form(config);  // validate before creating anything
  ensure_directory(out);
  RunContext ctx;
  ctx.threads = threads;
  ctx.output_dir = out;
  ctx.progress = terminal_progress();
  EngineEvaluator engine;
  Evaluation e = engine.evaluate(config, ctx);
  if (isatty(STDERR_FILENO)) std::cerr << "\n";
  write_json_file(out + "/result.json", e.result);
  write_json_file(out + "/config.resolved.json", canonical_form(config));
  std::cout << e.result.dump(2) << "\n";
  return 0;
}

const Command command("simulate", "simulate CONFIG.json [--set dotted.key=value ...] [--threads N] --out DIR", simulate);

}  // namespace
}  // namespace regocal::cli
