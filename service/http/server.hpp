#pragma once
// The regocal HTTP service (`regocal serve`): the REST API of docs/openapi.json over one SQLite
// store, with a pool of job workers. Usable in-process:
//
//   ServerOptions o; o.db_path = "/tmp/x.db"; o.port = 0;   // 0 = an ephemeral port
//   Server s(o); s.start(); httplib::Client c("127.0.0.1", s.port()); ...; s.stop();
//
// Start: migrates the store, requeues jobs a previous process left 'running' (their finished
// evaluations are in the run cache, so none is repeated), binds, starts the workers.
// Stop: stops accepting, lets requests and evaluations in flight finish, interrupts running jobs at
// their next evaluation boundary and puts them back in the queue, so a restart resumes them.
// One server per database file: restart recovery assumes no other server runs jobs on it.
#include <memory>
#include <string>
#include <vector>

#include "service/http/limits.hpp"

namespace regocal::http {

struct ServerOptions {
  std::string db_path;                  // a file (workers and requests use their own connections)
  std::string bind_address = "127.0.0.1";
  int port = 0;                         // 0 = ephemeral
  int workers = 0;                      // job workers; 0 = the number of cores (never more)
  int threads_per_job = 0;              // engine threads per evaluation; 0 = cores / workers
  int http_threads = 8;                 // concurrent connections served
  // Headers and body of one request must arrive within this (a client trickling a header line
  // every few seconds is dropped); connections at once from one client address.
  double request_deadline_s = 10.0;
  int max_connections_per_address = 16;
  // On a loopback address the Host header must name the bound address (127.0.0.1:PORT,
  // localhost:PORT, [::1]:PORT) or one of these names (with or without :PORT).
  std::vector<std::string> host_names;
  std::string token;                    // bearer token for write endpoints; empty = none (loopback only)
  RequestLimits limits;
  double idle_poll_s = 0.5;             // how often idle workers look at the queue
  // The engine files of every run the server simulates, one directory per run key
  // (service/http/run_files.hpp): under run_files_dir, or <db_path>.files when it is empty;
  // none when keep_run_files is false.
  bool keep_run_files = true;
  std::string run_files_dir;
};

class Server {
 public:
  // Checks the options (ConfigError naming the option): a non-loopback bind_address needs a token;
  // the token is trimmed, and one that is only whitespace is refused.
  explicit Server(ServerOptions options);
  ~Server();  // stop()
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  void start();         // throws std::runtime_error when the address cannot be bound
  void stop();          // graceful, idempotent
  int port() const;     // the bound port (after start)
  std::string url() const;  // "http://127.0.0.1:PORT"
  int workers() const;
  // Every (method, OpenAPI path) the server answers, for the documentation check.
  std::vector<std::pair<std::string, std::string>> routes() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// True for "localhost" and for addresses that parse (inet_pton, not a text prefix) as
// 127.0.0.0/8, ::1 (also "[::1]") or ::ffff:127.x.y.z. "127.evil.example" is not one.
bool is_loopback_address(const std::string& address);

}  // namespace regocal::http
