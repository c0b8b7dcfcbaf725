#pragma once
// The farm's messages (service/common/mpi_farm.hpp): JSON text in MPI_CHAR messages, one tag per
// kind. Included only by the farm's own sources, and only in a build with MPI.
//
//  rank 0 -> worker: run    {run_id, config, output_dir}            one single-seed run
//                    cancel {run_id}                                 stop that run (serve's cancel)
//                    ping   {}                                       rank 0 is alive (every beat)
//                    stop   {}                                       leave the worker loop
//  worker -> rank 0: hello  {pid, host, threads}                     once, at the start (threads: its
//                                                                    share of its node's cores)
//                    beat   {run_id, progress?}                      every beat, busy or idle
//                    result {run_id, ok, result | kind, field, message}
#include <mpi.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"

namespace regocal::farm {

enum Tag : int { kTagHello = 1, kTagRun, kTagResult, kTagBeat, kTagCancel, kTagStop, kTagPing };

// How often each side tells the other it is alive. A peer is given up after a silence of
// liveness_timeout_s (REGOCAL_FARM_LIVENESS_S, default 30 s: many beats, so a loaded machine
// delaying a few does not lose a rank).
constexpr double kBeatInterval_s = 1.0;
constexpr double kDefaultLivenessTimeout_s = 30.0;

double now_s();  // steady clock, seconds

// Sends that never block the sender: a send to a rank that died never completes, and a blocking
// send would hang whoever made it. The text is kept until MPI is done with it.
class Outbox {
 public:
  void send(int dest, int tag, const json& body);
  void progress();  // forgets the sends that completed
  bool empty();     // after progress(): every send completed
  bool pending_for(int dest) const;  // a send to `dest` has not completed (as of the last progress())

 private:
  struct Pending {
    int dest = 0;
    std::unique_ptr<std::string> text;
    MPI_Request request;
  };
  std::vector<Pending> pending_;
};

struct Message {
  int source = 0;
  int tag = 0;
  json body;
};

// The next message that has arrived for this process from `source` (MPI_ANY_SOURCE for any).
std::optional<Message> receive(int source);

}  // namespace regocal::farm
