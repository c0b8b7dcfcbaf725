#pragma once
// The job queue. A job moves queued -> running -> succeeded | failed | cancelled (or queued ->
// cancelled). Workers take jobs with claim_next_queued, which is one atomic UPDATE, so two workers
// (threads or processes) never get the same job. After a crash, requeue_interrupted puts the jobs
// that were running back in the queue; their finished evaluations are in the run cache, so the
// rerun does not repeat them.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "db/database.hpp"
#include "engine/config/config_reader.hpp"

namespace regocal {

enum class JobState { queued, running, succeeded, failed, cancelled };
std::string to_string(JobState s);
// Throws ConfigError on field "state" naming the allowed states.
JobState parse_job_state(const std::string& s);

struct Job {
  std::int64_t id = 0;
  json spec;                      // what to do, as submitted
  JobState state = JobState::queued;
  std::optional<std::string> simulant;  // spec field "simulant" when it is a string
  json progress;                  // latest progress report (null until one arrives)
  json result;                    // set when succeeded
  std::string error;              // set when failed
  bool cancel_requested = false;
  int attempts = 0;               // times a worker started it
  std::optional<std::string> worker;
  double created_at_s = 0.0;      // Unix seconds
  std::optional<double> started_at_s, finished_at_s, heartbeat_at_s;
  json to_json() const;           // timestamps as ISO 8601 strings (null when unset)
};

struct JobQuery {
  std::optional<JobState> state;
  std::optional<std::string> simulant;
  std::size_t limit = 100;                  // 1..10000
  std::optional<std::int64_t> before_id;    // keyset cursor: JobPage::next of the previous page
};
struct JobPage {
  std::vector<Job> jobs;                    // newest first
  std::optional<std::int64_t> next;
};

class JobStore {
 public:
  explicit JobStore(Database& db) : db_(db) {}

  std::int64_t create(const json& spec);  // spec must be a JSON object
  std::optional<Job> get(std::int64_t id) const;
  JobPage list(const JobQuery& q) const;

  // State changes return false (and change nothing) when the job is not in the required state,
  // e.g. it was cancelled meanwhile; they never move a finished job.
  bool mark_running(std::int64_t id, const std::string& worker);            // queued -> running
  bool update_progress(std::int64_t id, const json& progress);              // running only; also a heartbeat
  bool heartbeat(std::int64_t id);                                           // running only
  bool mark_succeeded(std::int64_t id, const json& result);                 // running -> succeeded
  bool mark_failed(std::int64_t id, const std::string& error);              // running -> failed
  bool mark_cancelled(std::int64_t id);                                      // queued|running -> cancelled
  // Queued: cancelled at once. Running: flags it (cancel_requested) for the worker, which stops
  // and calls mark_cancelled. Returns the state after the request; nullopt for an unknown id.
  std::optional<JobState> request_cancel(std::int64_t id);

  // Takes the oldest queued job for `worker` (marks it running); nullopt when the queue is empty.
  std::optional<Job> claim_next_queued(const std::string& worker);

  // For a server restarting alone on this database: every job left 'running' goes back to
  // 'queued' (or to 'cancelled' if a cancel had been requested). Returns how many were moved.
  std::size_t requeue_interrupted();
  // For several workers sharing a database: the same, but only for running jobs whose heartbeat
  // (or start) is older than `older_than_s` seconds.
  std::size_t requeue_stale(double older_than_s);

 private:
  Database& db_;
};

}  // namespace regocal
