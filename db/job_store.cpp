#include "db/job_store.hpp"

#include <cmath>

namespace regocal {

namespace {

constexpr const char* kJobColumns =
    "id, spec, state, simulant, progress, result, error, cancel_requested, attempts, worker, created_at, "
    "started_at, finished_at, heartbeat_at";

Job read_job(const Statement& s) {
  Job j;
  j.id = s.int64(0);
  j.spec = json::parse(s.text(1));
  j.state = parse_job_state(s.text(2));
  j.simulant = s.optional_text(3);
  if (auto p = s.optional_text(4)) j.progress = json::parse(*p);
  if (auto r = s.optional_text(5)) j.result = json::parse(*r);
  j.error = s.optional_text(6).value_or("");
  j.cancel_requested = s.int64(7) != 0;
  j.attempts = static_cast<int>(s.int64(8));
  j.worker = s.optional_text(9);
  j.created_at_s = s.real(10);
  j.started_at_s = s.optional_real(11);
  j.finished_at_s = s.optional_real(12);
  j.heartbeat_at_s = s.optional_real(13);
  return j;
}

json time_or_null(const std::optional<double>& t) { return t ? json(iso8601_utc(*t)) : json(nullptr); }

}  // namespace

std::string to_string(JobState s) {
  switch (s) {
    case JobState::queued: return "queued";
    case JobState::running: return "running";
    case JobState::succeeded: return "succeeded";
    case JobState::failed: return "failed";
    case JobState::cancelled: return "cancelled";
  }
  return "unknown";
}

JobState parse_job_state(const std::string& s) {
  for (JobState st : {JobState::queued, JobState::running, JobState::succeeded, JobState::failed, JobState::cancelled}) {
    if (to_string(st) == s) return st;
  }
  throw ConfigError("state", "'" + s + "' is not a job state; must be one of queued, running, succeeded, failed, cancelled");
}

json Job::to_json() const {
  return {{"id", id},
          {"spec", spec},
          {"state", to_string(state)},
          {"simulant", simulant ? json(*simulant) : json(nullptr)},
          {"progress", progress},
          {"result", result},
          {"error", error.empty() ? json(nullptr) : json(error)},
          {"cancel_requested", cancel_requested},
          {"attempts", attempts},
          {"worker", worker ? json(*worker) : json(nullptr)},
          {"created_at", iso8601_utc(created_at_s)},
          {"started_at", time_or_null(started_at_s)},
          {"finished_at", time_or_null(finished_at_s)},
          {"heartbeat_at", time_or_null(heartbeat_at_s)}};
}

std::int64_t JobStore::create(const json& spec) {
  if (!spec.is_object()) throw ConfigError("spec", "a job spec must be a JSON object");
  std::optional<std::string> simulant;
  if (auto it = spec.find("simulant"); it != spec.end() && it->is_string()) simulant = it->get<std::string>();
  return db_.transaction([&] {
    Statement s(db_, "INSERT INTO jobs (spec, simulant, created_at) VALUES (?, ?, ?)");
    s.bind(1, spec.dump()).bind(2, simulant).bind(3, unix_now_s());
    s.run();
    return db_.last_insert_rowid();
  });
}

std::optional<Job> JobStore::get(std::int64_t id) const {
  Statement s(db_, std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = ?");
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return read_job(s);
}

JobPage JobStore::list(const JobQuery& q) const {
  if (q.limit < 1 || q.limit > 10000) {
    throw ConfigError("limit", "must be in [1, 10000], got " + std::to_string(q.limit));
  }
  std::string sql = std::string("SELECT ") + kJobColumns + " FROM jobs WHERE 1";
  if (q.state) sql += " AND state = ?";
  if (q.simulant) sql += " AND simulant = ?";
  if (q.before_id) sql += " AND id < ?";
  sql += " ORDER BY id DESC LIMIT ?";
  Statement s(db_, sql);
  int i = 1;
  if (q.state) s.bind(i++, to_string(*q.state));
  if (q.simulant) s.bind(i++, *q.simulant);
  if (q.before_id) s.bind(i++, *q.before_id);
  s.bind(i, static_cast<std::int64_t>(q.limit + 1));
  JobPage page;
  while (s.step()) {
    if (page.jobs.size() == q.limit) {
      page.next = page.jobs.back().id;
      break;
    }
    page.jobs.push_back(read_job(s));
  }
  return page;
}

bool JobStore::mark_running(std::int64_t id, const std::string& worker) {
  const double now = unix_now_s();
  Statement s(db_,
              "UPDATE jobs SET state = 'running', worker = ?, started_at = ?, heartbeat_at = ?, "
              "attempts = attempts + 1 WHERE id = ? AND state = 'queued'");
  s.bind(1, worker).bind(2, now).bind(3, now).bind(4, id);
  s.run();
  return db_.changes() == 1;
}

bool JobStore::update_progress(std::int64_t id, const json& progress) {
  Statement s(db_, "UPDATE jobs SET progress = ?, heartbeat_at = ? WHERE id = ? AND state = 'running'");
  s.bind(1, progress.dump()).bind(2, unix_now_s()).bind(3, id);
  s.run();
  return db_.changes() == 1;
}

bool JobStore::heartbeat(std::int64_t id) {
  Statement s(db_, "UPDATE jobs SET heartbeat_at = ? WHERE id = ? AND state = 'running'");
  s.bind(1, unix_now_s()).bind(2, id);
  s.run();
  return db_.changes() == 1;
}

bool JobStore::mark_succeeded(std::int64_t id, const json& result) {
  Statement s(db_,
              "UPDATE jobs SET state = 'succeeded', result = ?, finished_at = ?, worker = NULL "
              "WHERE id = ? AND state = 'running'");
  s.bind(1, result.dump()).bind(2, unix_now_s()).bind(3, id);
  s.run();
  return db_.changes() == 1;
}

bool JobStore::mark_failed(std::int64_t id, const std::string& error) {
  Statement s(db_,
              "UPDATE jobs SET state = 'failed', error = ?, finished_at = ?, worker = NULL "
              "WHERE id = ? AND state = 'running'");
  s.bind(1, error).bind(2, unix_now_s()).bind(3, id);
  s.run();
  return db_.changes() == 1;
}

bool JobStore::mark_cancelled(std::int64_t id) {
  Statement s(db_,
              "UPDATE jobs SET state = 'cancelled', finished_at = ?, worker = NULL "
              "WHERE id = ? AND state IN ('queued', 'running')");
  s.bind(1, unix_now_s()).bind(2, id);
  s.run();
  return db_.changes() == 1;
}

std::optional<JobState> JobStore::request_cancel(std::int64_t id) {
  return db_.transaction([&]() -> std::optional<JobState> {
    auto job = get(id);
    if (!job) return std::nullopt;
    if (job->state == JobState::queued) {
      mark_cancelled(id);
      return JobState::cancelled;
    }
    if (job->state == JobState::running) {
      Statement s(db_, "UPDATE jobs SET cancel_requested = 1 WHERE id = ?");
      s.bind(1, id);
      s.run();
    }
    return job->state;
  });
}

std::optional<Job> JobStore::claim_next_queued(const std::string& worker) {
  const double now = unix_now_s();
  // One statement: picking and marking cannot be split by another worker.
  Statement s(db_,
              std::string("UPDATE jobs SET state = 'running', worker = ?, started_at = ?, heartbeat_at = ?, "
                          "attempts = attempts + 1 WHERE id = (SELECT id FROM jobs WHERE state = 'queued' "
                          "ORDER BY id LIMIT 1) RETURNING ") +
                  kJobColumns);
  s.bind(1, worker).bind(2, now).bind(3, now);
  if (!s.step()) return std::nullopt;
  Job j = read_job(s);
  s.run();
  return j;
}

std::size_t JobStore::requeue_interrupted() {
  return db_.transaction([&] {
    Statement c(db_,
                "UPDATE jobs SET state = 'cancelled', finished_at = ?, worker = NULL "
                "WHERE state = 'running' AND cancel_requested = 1");
    c.bind(1, unix_now_s());
    c.run();
    std::size_t n = static_cast<std::size_t>(db_.changes());
    Statement s(db_,
                "UPDATE jobs SET state = 'queued', worker = NULL, started_at = NULL, heartbeat_at = NULL "
                "WHERE state = 'running'");
    s.run();
    return n + static_cast<std::size_t>(db_.changes());
  });
}

std::size_t JobStore::requeue_stale(double older_than_s) {
  if (!(older_than_s >= 0) || !std::isfinite(older_than_s)) {
    throw ConfigError("older_than_s", "must be a finite number >= 0 s");
  }
  const double cutoff = unix_now_s() - older_than_s;
  return db_.transaction([&] {
    const char* stale = "state = 'running' AND coalesce(heartbeat_at, started_at, created_at) < ?";
    Statement c(db_, std::string("UPDATE jobs SET state = 'cancelled', finished_at = ?, worker = NULL WHERE ") +
                         stale + " AND cancel_requested = 1");
    c.bind(1, unix_now_s()).bind(2, cutoff);
    c.run();
    std::size_t n = static_cast<std::size_t>(db_.changes());
    Statement s(db_,
                std::string("UPDATE jobs SET state = 'queued', worker = NULL, started_at = NULL, heartbeat_at = NULL "
                            "WHERE ") +
                    stale);
    s.bind(1, cutoff);
    s.run();
    return n + static_cast<std::size_t>(db_.changes());
  });
}

}  // namespace regocal
