// regocal serve --db FILE [--port N] [--bind ADDR] [--workers N] [--token-file F] [--run-files DIR | --no-run-files] ...
// The HTTP service (service/http/server.hpp, API in docs/openapi.json). The first line on stdout
// is the bound URL, so scripts starting it on port 0 can read where it listens. SIGTERM or SIGINT:
// stop accepting, finish evaluations in flight, requeue running jobs, exit 0.
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <pthread.h>

#include "service/cli/command.hpp"
#include "service/common/api_client.hpp"
#include "service/http/run_files.hpp"
#include "service/http/server.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage =
    "serve --db FILE [--port N] [--bind ADDR] [--workers N] [--token-file F] [--threads-per-job N] "
    "[--http-threads N] [--max-particles N] [--max-budget N] [--max-simulated-time-s T] [--max-particle-steps N] [--max-wall-s T] [--max-body-bytes N] [--request-deadline-s T] [--max-connections-per-address N] [--host-name NAME]... [--run-files DIR | --no-run-files]  "
    "(token also from $REGOCAL_TOKEN)";

int serve(const Args& args) {
  ArgParser p(args);
  http::ServerOptions o;
  auto db = p.option("db");
  if (!db) throw UsageError("--db FILE is required");
  o.db_path = *db;
  o.port = p.integer_option("port", 8080, 0, 65535);
  o.bind_address = p.option("bind").value_or("127.0.0.1");
  o.workers = p.integer_option("workers", 0, 0, 1024);
  o.threads_per_job = p.integer_option("threads-per-job", 0, 0, 256);
  o.http_threads = p.integer_option("http-threads", 8, 1, 256);
  o.limits.max_particles = p.integer_option("max-particles", static_cast<int>(o.limits.max_particles), 1, 2000000);
  o.limits.max_budget = p.integer_option("max-budget", o.limits.max_budget, 1, 100000);
  o.limits.max_simulated_time_s = p.number_option("max-simulated-time-s", o.limits.max_simulated_time_s, 1e-6, 1e6);
  o.request_deadline_s = p.number_option("request-deadline-s", o.request_deadline_s, 0.1, 3600);
  o.max_connections_per_address = p.integer_option("max-connections-per-address", o.max_connections_per_address, 1, 10000);
  o.host_names = p.options("host-name");
  o.limits.max_particle_steps = p.number_option("max-particle-steps", o.limits.max_particle_steps, 1.0, 1e18);
  o.limits.max_wall_s = p.number_option("max-wall-s", o.limits.max_wall_s, 1.0, 1e7);
  o.limits.max_body_bytes = static_cast<std::size_t>(p.integer_option("max-body-bytes", static_cast<int>(o.limits.max_body_bytes), 1024, 1 << 30));
  // The engine files of the runs the server simulates: DIR/<run key>/ (default FILE.files).
  const auto run_files = p.option("run-files");
  o.keep_run_files = !p.flag("no-run-files");
  if (run_files && !o.keep_run_files) throw UsageError("--run-files DIR and --no-run-files exclude each other");
  if (run_files && run_files->empty()) throw UsageError("--run-files needs a directory");
  o.run_files_dir = run_files.value_or("");
  const auto token_file = p.option("token-file");
  o.token = read_token(token_file);  // trimmed: whitespace is never part of a token
  // A variable that is set but blank is a mistake, not "no token": refuse it rather than serve open.
  if (const char* env = std::getenv("REGOCAL_TOKEN"); !token_file && env && *env && o.token.empty()) {
    throw ConfigError("REGOCAL_TOKEN", "is set but holds only whitespace; unset it or give a token");
  }
  if (!p.positionals().empty()) throw UsageError("serve takes no positional arguments");

  // Block the stop signals in every thread (the server's threads inherit the mask) and wait for
  // them here, so the shutdown runs in ordinary code, not in a signal handler.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);  // a client closing early must not kill the server

  http::Server server(o);
  server.start();
  std::cout << server.url() << std::endl;
  std::cerr << "regocal serve: " << server.workers() << " worker(s), database " << o.db_path
            << (o.keep_run_files ? ", run files under " + (o.run_files_dir.empty() ? http::RunFiles::default_root(o.db_path) : o.run_files_dir) : ", no run files")
            << (o.token.empty() ? "; no token: write endpoints are open to local users" : "; write endpoints need the bearer token")
            << "\n";
  int sig = 0;
  sigwait(&stop_signals, &sig);
  std::cerr << "regocal serve: " << (sig == SIGTERM ? "SIGTERM" : "SIGINT") << ", finishing evaluations in flight\n";
  server.stop();
  std::cerr << "regocal serve: stopped\n";
  return 0;
}

const Command command("serve", kUsage, serve);

}  // namespace

}  // namespace regocal::cli
