#pragma once
// `regocal <command> ...`: each subcommand lives in its own file in service/cli/ and registers
// itself with a static Command object. Errors are caught once, in main.cpp, and become a message
// on stderr and a non-zero exit code.
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace regocal::cli {

using Args = std::vector<std::string>;  // the arguments after the command name

struct Command {
  Command(std::string name, std::string usage, std::function<int(const Args&)> run);
};

struct CommandInfo {
  std::string name;
  std::string usage;
  std::function<int(const Args&)> run;
};
std::vector<CommandInfo>& commands();

// Thrown for a bad command line; main prints the message and the command's usage, exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Small argument helpers shared by every command: `--name value` options and positionals.
class ArgParser {
 public:
  explicit ArgParser(const Args& args);
  // Returns the value of --name (and consumes it); empty optional when absent.
  std::optional<std::string> option(const std::string& name);
  std::vector<std::string> options(const std::string& name);  // repeatable (--set a=1 --set b=2)
  bool flag(const std::string& name);
  int integer_option(const std::string& name, int fallback, int lo, int hi);
  // --name X, a number in [lo, hi] (`what` says what it counts, e.g. "seconds"); UsageError
  // "--name must be a number of <what> in [lo, hi], got 'X'" otherwise.
  double number_option(const std::string& name, double fallback, double lo, double hi, const std::string& what = "");
  // --threads N of a command that runs the engine: 0 (all cores, the default) to 256.
  int threads();
  // The remaining positional arguments; throws UsageError if any unknown --option is left.
  std::vector<std::string> positionals();
  // The one positional argument of a command (read after every option); UsageError "expected
  // exactly one <what>" otherwise.
  std::string single_positional(const std::string& what);

 private:
  std::vector<std::string> args_;
  std::vector<bool> used_;
};

// The value of an option a command cannot run without; UsageError `message` when it is absent.
std::string required(const std::optional<std::string>& value, const std::string& message);

// --coefficients stylised|engine of the commands on the reduced lab model (default stylised).
std::string coefficients_option(ArgParser& p);

// JOB --db FILE --out DIR [--threads N]: a command that runs a job through the run cache.
struct CachedJobArgs {
  std::string job, db, out;
  int threads = 0;
  std::string simulant, fidelity;  // --simulant SHEET.json [--fidelity F] instead of JOB (calibrate, diagnose)
  bool plan_only = false;          // --plan (with --simulant): write the job built from the sheet and stop
};

// Reads --db, --out and --threads, then the command's own options (`own`, which must read every
// other option: the positional comes last), then the one positional `job_name`; --db and --out are
// required.
CachedJobArgs read_cached_job_args(ArgParser& p, const std::string& job_name, const std::function<void()>& own = {});
// The same, with `--simulant SHEET.json` (and, when `fidelity_option`, `--fidelity F`) allowed in
// place of the positional job: exactly one of the two. `--plan` (with --simulant) asks for the job
// only: --db is then not needed.
CachedJobArgs read_job_or_sheet_args(ArgParser& p, const std::string& job_name, bool fidelity_option,
                                     const std::function<void()>& own = {});

}  // namespace regocal::cli
