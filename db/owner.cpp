#include "db/owner.hpp"

#include <cerrno>
#include <csignal>
#include <fstream>
#include <sstream>
#include <vector>

#include <unistd.h>

namespace regocal::detail {

namespace {

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown-host";
  return buf;
}

// State letter and start time of a process from /proc/<pid>/stat. The command name (field 2) is
// in parentheses and may itself contain spaces or ')', so fields are counted after the last ')'.
bool read_stat(long pid, char& state, std::string& start) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  if (!f) return false;
  std::string line;
  std::getline(f, line);
  auto close = line.rfind(')');
  if (close == std::string::npos) return false;
  std::istringstream rest(line.substr(close + 1));
  std::vector<std::string> fields;
  std::string tok;
  while (rest >> tok) fields.push_back(tok);
  // fields[0] is field 3 (state); field 22 (starttime) is fields[19].
  if (fields.size() < 20) return false;
  state = fields[0].empty() ? '?' : fields[0][0];
  start = fields[19];
  return true;
}

}  // namespace

ProcessIdentity this_process() {
  ProcessIdentity p;
  p.host = host_name();
  p.pid = static_cast<long>(getpid());
  char state = '?';
  if (!read_stat(p.pid, state, p.start)) p.start = "";
  return p;
}

bool process_is_gone(const ProcessIdentity& p) {
  if (p.host != host_name()) return false;
  char state = '?';
  std::string start;
  if (read_stat(p.pid, state, start)) {
    if (state == 'Z' || state == 'X') return true;
    return !p.start.empty() && start != p.start;
  }
  // No /proc entry: either the process is gone or /proc is unavailable; ask the kernel.
  if (kill(static_cast<pid_t>(p.pid), 0) == 0) return false;
  return errno == ESRCH;
}

}  // namespace regocal::detail
