#include <cstdlib>
#include <iostream>

#include <unistd.h>

#include "engine/config/config_reader.hpp"
#include "engine/core/format_number.hpp"
#include "engine/evaluator/concurrency.hpp"
#include "engine/experiments/experiment.hpp"
#include "service/cli/command.hpp"
#include "service/common/mpi_farm.hpp"

namespace regocal::cli {

std::vector<CommandInfo>& commands() {
  static std::vector<CommandInfo> all;
  return all;
}

Command::Command(std::string name, std::string usage, std::function<int(const Args&)> run) {
  commands().push_back({std::move(name), std::move(usage), std::move(run)});
}

ArgParser::ArgParser(const Args& args) : args_(args), used_(args.size(), false) {}

std::optional<std::string> ArgParser::option(const std::string& name) {
  std::optional<std::string> v;
  for (size_t i = 0; i < args_.size(); ++i) {
    if (used_[i]) continue;
    if (args_[i] == "--" + name) {
      if (i + 1 >= args_.size()) throw UsageError("option --" + name + " needs a value");
      used_[i] = used_[i + 1] = true;
      v = args_[i + 1];
      ++i;
    } else if (args_[i].rfind("--" + name + "=", 0) == 0) {
      used_[i] = true;
      v = args_[i].substr(name.size() + 3);
    }
  }
  return v;
}

std::vector<std::string> ArgParser::options(const std::string& name) {
  std::vector<std::string> out;
  for (size_t i = 0; i < args_.size(); ++i) {
    if (used_[i]) continue;
    if (args_[i] == "--" + name) {
      if (i + 1 >= args_.size()) throw UsageError("option --" + name + " needs a value");
      used_[i] = used_[i + 1] = true;
      out.push_back(args_[i + 1]);
      ++i;
    } else if (args_[i].rfind("--" + name + "=", 0) == 0) {
      used_[i] = true;
      out.push_back(args_[i].substr(name.size() + 3));
    }
  }
  return out;
}

bool ArgParser::flag(const std::string& name) {
  bool found = false;
  for (size_t i = 0; i < args_.size(); ++i) {
    if (!used_[i] && args_[i] == "--" + name) used_[i] = found = true;
  }
  return found;
}

int ArgParser::integer_option(const std::string& name, int fallback, int lo, int hi) {
  auto v = option(name);
  if (!v) return fallback;
  try {
    size_t pos = 0;
    int n = std::stoi(*v, &pos);
    if (pos != v->size() || n < lo || n > hi) throw std::out_of_range("range");
    return n;
  } catch (const std::exception&) {
    throw UsageError("--" + name + " must be an integer in [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "], got '" + *v + "'");
  }
}

double ArgParser::number_option(const std::string& name, double fallback, double lo, double hi, const std::string& what) {
  auto v = option(name);
  if (!v) return fallback;
  char* end = nullptr;
  const double x = std::strtod(v->c_str(), &end);
  if (v->empty() || end != v->c_str() + v->size() || !(x >= lo && x <= hi)) {
    throw UsageError("--" + name + " must be a number" + (what.empty() ? "" : " of " + what) + " in [" + format_number(lo) + ", " +
                     format_number(hi) + "], got '" + *v + "'");
  }
  return x;
}

int ArgParser::threads() { return integer_option("threads", 0, 0, 256); }

std::string ArgParser::single_positional(const std::string& what) {
  auto pos = positionals();
  if (pos.size() != 1) throw UsageError("expected exactly one " + what);
  return pos[0];
}

std::string required(const std::optional<std::string>& value, const std::string& message) {
  if (!value) throw UsageError(message);
  return *value;
}

std::string coefficients_option(ArgParser& p) {
  const std::string set = p.option("coefficients").value_or("stylised");
  if (set != "stylised" && set != "engine") throw UsageError("--coefficients must be 'stylised' or 'engine', not '" + set + "'");
  return set;
}

CachedJobArgs read_cached_job_args(ArgParser& p, const std::string& job_name, const std::function<void()>& own) {
  auto db = p.option("db");
  auto out = p.option("out");
  CachedJobArgs a;
  a.threads = p.threads();
  if (own) own();
  a.job = p.single_positional(job_name);
  a.db = required(db, "--db FILE is required");
  a.out = required(out, "--out DIR is required");
  return a;
}

CachedJobArgs read_job_or_sheet_args(ArgParser& p, const std::string& job_name, bool fidelity_option, const std::function<void()>& own) {
  auto db = p.option("db");
  auto out = p.option("out");
  CachedJobArgs a;
  a.threads = p.threads();
  const auto simulant = p.option("simulant");
  const auto fidelity = fidelity_option ? p.option("fidelity") : std::nullopt;
  a.plan_only = p.flag("plan");
  if (a.plan_only && !simulant) throw UsageError("--plan goes with --simulant SHEET.json (it writes the job built from the sheet)");
  if (own) own();
  const std::vector<std::string> rest = p.positionals();
  if (simulant) {
    if (!rest.empty()) throw UsageError("give " + job_name + " or --simulant SHEET.json, not both");
    a.simulant = *simulant;
  } else {
    if (fidelity) throw UsageError("--fidelity goes with --simulant SHEET.json (a job file states its own fidelity)");
    if (rest.size() != 1) throw UsageError("expected exactly one " + job_name + " (or --simulant SHEET.json)");
    a.job = rest[0];
  }
  a.fidelity = fidelity.value_or("");
  a.db = a.plan_only ? db.value_or("") : required(db, "--db FILE is required");
  a.out = required(out, "--out DIR is required");
  return a;
}

std::vector<std::string> ArgParser::positionals() {
  std::vector<std::string> out;
  for (size_t i = 0; i < args_.size(); ++i) {
    if (used_[i]) continue;
    if (args_[i].rfind("--", 0) == 0) throw UsageError("unknown option " + args_[i]);
    out.push_back(args_[i]);
  }
  return out;
}

}  // namespace regocal::cli

int main(int argc, char** argv) {
  // The OpenMP wait policy for this machine: spin when nothing else runs, else sleep at once
  // (engine/evaluator/concurrency.hpp). Re-executes once, before anything else happens.
  regocal::reexec_with_openmp_wait_policy(argv);
  // Under mpirun / srun: ranks other than 0 are the evaluation farm's workers and run no command;
  // rank 0 runs it with the farm behind its run cache (service/common/mpi_farm.hpp).
  regocal::MpiSession mpi(argc, argv);
  if (mpi.is_worker()) return mpi.run_worker();
  using namespace regocal::cli;
  auto usage_all = [] {
    std::cerr << "usage: regocal <command> [options]\ncommands:\n";
    for (const auto& c : commands()) std::cerr << "  " << c.usage << "\n";
  };
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "help") {
    usage_all();
    return argc < 2 ? 2 : 0;
  }
  std::string name = argv[1];
  for (const auto& c : commands()) {
    if (c.name != name) continue;
    Args args(argv + 2, argv + argc);
    try {
      return c.run(args);
    } catch (const UsageError& e) {
      std::cerr << "regocal " << name << ": " << e.what() << "\nusage: " << c.usage << "\n";
      return 2;
    } catch (const regocal::ConfigError& e) {
      std::cerr << "regocal " << name << ": invalid input: " << e.what() << "\n";
      return 3;
    } catch (const regocal::SimulationError& e) {
      std::cerr << "regocal " << name << ": simulation stopped: " << e.what() << "\n";
      return 4;
    } catch (const std::exception& e) {
      std::cerr << "regocal " << name << ": error: " << e.what() << "\n";
      return 1;
    }
  }
  std::cerr << "regocal: unknown command '" << name << "'\n";
  usage_all();
  return 2;
}
