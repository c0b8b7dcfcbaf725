#include "engine/liggghts/liggghts_process.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <memory>
#include <mutex>
#include <thread>

#include "engine/core/errors.hpp"

extern char** environ;

namespace regocal {

namespace {

constexpr std::size_t kTailLines = 40;

bool is_executable(const std::string& path) { return !path.empty() && access(path.c_str(), X_OK) == 0; }

std::string find_on_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  std::size_t start = 0;
  while (start <= dirs.size()) {
    std::size_t end = dirs.find(':', start);
    if (end == std::string::npos) end = dirs.size();
    std::string candidate = dirs.substr(start, end - start) + "/" + name;
    if (end > start && is_executable(candidate)) return candidate;
    start = end + 1;
  }
  return "";
}

// An MPI launcher's variables would make the child join our own MPI job (Open MPI's singleton init
// reads OMPI_*/PMIX_*): the child gets a clean environment of its own.
std::vector<std::string> child_environment() {
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) {
    const std::string v = *e;
    bool mpi = false;
    for (const char* prefix : {"OMPI_", "PMIX_", "OPAL_", "PRTE_", "ORTE_", "HYDRA_", "PMI_"}) {
      mpi = mpi || v.rfind(prefix, 0) == 0;
    }
    if (!mpi) env.push_back(v);
  }
  return env;
}

// "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd, git commit
// unknown)" -> "LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd".
std::string version_of_banner(const std::string& line) {
  const std::string tag = "(Version ";
  std::size_t a = line.find(tag);
  if (a == std::string::npos) return "";
  a += tag.size();
  std::size_t b = line.find(", git commit", a);
  if (b == std::string::npos) b = line.find(')', a);
  return line.substr(a, b == std::string::npos ? std::string::npos : b - a);
}

LiggghtsInstall look_up() {
  LiggghtsInstall in;
  const char* chosen = std::getenv("REGOCAL_LIGGGHTS");
  in.binary = chosen && *chosen ? std::string(chosen) : find_on_path("liggghts");
  if (!is_executable(in.binary)) {
    throw ConfigError("engine", std::string("'liggghts' needs the LIGGGHTS binary: ") +
                                    (chosen && *chosen ? "REGOCAL_LIGGGHTS=" + std::string(chosen) + " is not executable"
                                                       : "none on PATH and REGOCAL_LIGGGHTS is not set") +
                                    " (Debian: apt-get install liggghts; scripts/setup.sh installs it)");
  }
  // `liggghts -h` prints its banner first and exits without reading any input.
  std::string banner;
  ProcessOutcome o = run_process({in.binary, "-log", "none", "-h"}, "/",
                                 [&banner](const std::string& l) {
                                   if (banner.empty() && l.rfind("LIGGGHTS (Version", 0) == 0) banner = l;
                                 },
                                 nullptr);
  in.version = version_of_banner(banner);
  if (in.version.empty()) {
    throw ConfigError("engine", "'" + in.binary + " -h' printed no 'LIGGGHTS (Version ...)' banner (exit " +
                                    std::to_string(o.exit_code) + "): not a LIGGGHTS binary?");
  }
  return in;
}

void kill_group(pid_t pid, int signal) { ::kill(-pid, signal); }

}  // namespace

const LiggghtsInstall& liggghts_install() {
  static std::mutex m;
  static std::unique_ptr<LiggghtsInstall> found;
  std::lock_guard<std::mutex> lock(m);
  if (!found) found = std::make_unique<LiggghtsInstall>(look_up());  // a failed look-up is retried next time
  return *found;
}

std::vector<std::string> liggghts_command(const LiggghtsInstall& install, int ranks, const std::string& input,
                                          const std::string& log) {
  std::vector<std::string> argv;
  if (ranks > 1) {
    argv = {"mpirun", "-np", std::to_string(ranks), "--bind-to", "none", "--oversubscribe"};
    if (geteuid() == 0) argv.push_back("--allow-run-as-root");
  }
  for (const std::string& a : {install.binary, std::string("-in"), input, std::string("-log"), log}) argv.push_back(a);
  return argv;
}

ProcessOutcome run_process(const std::vector<std::string>& argv, const std::string& dir,
                           const std::function<void(const std::string&)>& on_line,
                           const std::atomic<bool>* cancel) {
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw SimulationError(std::string("cannot create a pipe: ") + std::strerror(errno));
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, fds[1], STDERR_FILENO);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addchdir_np(&actions, dir.c_str());
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&attr, 0);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  std::vector<std::string> env = child_environment();
  std::vector<char*> envp;
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, args[0], &actions, &attr, args.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  close(fds[1]);
  if (spawned != 0) {
    close(fds[0]);
    throw SimulationError("cannot start '" + argv[0] + "': " + std::strerror(spawned));
  }

  ProcessOutcome out;
  std::deque<std::string> tail;
  std::string pending;
  auto emit = [&](const std::string& line) {
    if (on_line) on_line(line);
    tail.push_back(line);
    if (tail.size() > kTailLines) tail.pop_front();
  };
  char buffer[4096];
  bool open = true;
  auto killed_at = std::chrono::steady_clock::time_point{};
  while (open) {
    if (cancel && cancel->load() && !out.cancelled) {
      out.cancelled = true;
      kill_group(pid, SIGTERM);
      killed_at = std::chrono::steady_clock::now();
    }
    if (out.cancelled && std::chrono::steady_clock::now() - killed_at > std::chrono::seconds(5)) kill_group(pid, SIGKILL);
    pollfd p{fds[0], POLLIN, 0};
    if (poll(&p, 1, 200) <= 0) continue;
    const ssize_t n = read(fds[0], buffer, sizeof buffer);
    if (n <= 0) {
      if (n < 0 && errno == EINTR) continue;
      open = false;
      break;
    }
    pending.append(buffer, static_cast<std::size_t>(n));
    for (std::size_t nl; (nl = pending.find('\n')) != std::string::npos;) {
      emit(pending.substr(0, nl));
      pending.erase(0, nl + 1);
    }
  }
  if (!pending.empty()) emit(pending);
  close(fds[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  out.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  out.tail.assign(tail.begin(), tail.end());
  return out;
}

}  // namespace regocal
