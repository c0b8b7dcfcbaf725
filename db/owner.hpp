#pragma once
// Internal to db/: who this process is, and whether another claimant process is still alive.
#include <string>

namespace regocal::detail {

struct ProcessIdentity {
  std::string host;
  long pid = 0;
  std::string start;  // process start time in clock ticks since boot (/proc/<pid>/stat field 22)
};

// This process (computed on each call: a forked child has its own pid and start time).
ProcessIdentity this_process();

// True when `p` runs on this host and is certainly gone: no such pid, a zombie, or a different
// process now holding the pid (other start time). False when alive or on another host.
bool process_is_gone(const ProcessIdentity& p);

}  // namespace regocal::detail
