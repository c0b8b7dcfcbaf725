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
  // The remaining positional arguments; throws UsageError if any unknown --option is left.
  std::vector<std::string> positionals();

 private:
  std::vector<std::string> args_;
  std::vector<bool> used_;
};

}  // namespace regocal::cli
