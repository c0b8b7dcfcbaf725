#pragma once
// Finding and running the LIGGGHTS binary (Debian package `liggghts`, LIGGGHTS-PUBLIC 3.8): the one
// place the engine starts another program. Engine-internal (engine/liggghts/ only).
#include <atomic>
#include <functional>
#include <string>
#include <vector>

namespace regocal {

struct LiggghtsInstall {
  std::string binary;   // absolute path: $REGOCAL_LIGGGHTS, else `liggghts` found on PATH
  std::string version;  // from its banner: "LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd"
};

// The installed LIGGGHTS, looked up once per process (its version is part of every LIGGGHTS run's
// cache key, so a changed LIGGGHTS never serves stale cache entries). Throws ConfigError on field
// "engine" when there is none, saying how to install it.
const LiggghtsInstall& liggghts_install();

// The command that runs `binary -in input -log log` on `ranks` MPI ranks: the binary alone for one
// rank, else `mpirun -np N --bind-to none --oversubscribe` (plus --allow-run-as-root for root).
std::vector<std::string> liggghts_command(const LiggghtsInstall& install, int ranks, const std::string& input,
                                          const std::string& log);

struct ProcessOutcome {
  int exit_code = 0;       // the program's exit status; 128 + N when killed by signal N
  bool cancelled = false;  // stopped because *cancel became true
  std::vector<std::string> tail;  // the last lines it printed (stdout and stderr merged)
};

// Runs `argv` with working directory `dir`, stdout and stderr merged into one pipe; `on_line` gets
// every line as it comes. The program runs in its own process group, killed (SIGTERM, then SIGKILL)
// when *cancel turns true. The environment is ours minus Open MPI's and PMIx's variables, so a
// LIGGGHTS started by a regocal rank under mpirun (the MPI farm) is a job of its own, not a
// process of ours. Throws SimulationError when the program cannot be started.
ProcessOutcome run_process(const std::vector<std::string>& argv, const std::string& dir,
                           const std::function<void(const std::string&)>& on_line,
                           const std::atomic<bool>* cancel);

}  // namespace regocal
