#include "db/schema.hpp"

namespace regocal::detail {

// All timestamps are REAL Unix seconds (UTC); all *_json / inputs / results columns hold JSON text
// and are checked with json_valid so a malformed document can never be stored.
const std::vector<std::string>& schema_migrations() {
  static const std::vector<std::string> m = {
      // v1: run cache, claims, jobs, simulants, measurements.
      R"sql(
CREATE TABLE runs (
  key            TEXT PRIMARY KEY,        -- hex SHA-256 of `inputs` (the canonical form)
  engine_version TEXT NOT NULL,
  experiment     TEXT NOT NULL,
  simulant       TEXT,                    -- config field "simulant" when present
  seed           INTEGER,
  fidelity       TEXT,
  inputs         TEXT NOT NULL CHECK (json_valid(inputs)),
  results        TEXT NOT NULL CHECK (json_valid(results)),
  wall_s         REAL NOT NULL CHECK (wall_s >= 0),
  created_at     REAL NOT NULL
);
-- Listing is newest first with (created_at, key) as the keyset cursor; each filter has an index
-- that already ends in that order so a page is an index range scan, not a sort.
CREATE INDEX runs_by_created ON runs (created_at, key);
CREATE INDEX runs_by_experiment ON runs (experiment, created_at, key);
CREATE INDEX runs_by_simulant ON runs (simulant, created_at, key);
CREATE INDEX runs_by_engine ON runs (engine_version, created_at, key);

-- A key being simulated right now. The owner is identified by host, pid and the process start
-- time (so a reused pid is not mistaken for the owner); heartbeat_at is refreshed while it works.
CREATE TABLE run_claims (
  key          TEXT PRIMARY KEY,
  owner_host   TEXT NOT NULL,
  owner_pid    INTEGER NOT NULL,
  owner_start  TEXT NOT NULL,
  claimed_at   REAL NOT NULL,
  heartbeat_at REAL NOT NULL
);

CREATE TABLE jobs (
  id               INTEGER PRIMARY KEY AUTOINCREMENT,
  spec             TEXT NOT NULL CHECK (json_valid(spec)),
  state            TEXT NOT NULL DEFAULT 'queued'
                   CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
  simulant         TEXT,
  progress         TEXT CHECK (progress IS NULL OR json_valid(progress)),
  result           TEXT CHECK (result IS NULL OR json_valid(result)),
  error            TEXT,
  cancel_requested INTEGER NOT NULL DEFAULT 0,
  attempts         INTEGER NOT NULL DEFAULT 0,  -- times a worker has started it
  worker           TEXT,                        -- who runs it now (NULL unless running)
  heartbeat_at     REAL,
  created_at       REAL NOT NULL,
  started_at       REAL,
  finished_at      REAL
);
CREATE INDEX jobs_by_state ON jobs (state, id);
CREATE INDEX jobs_by_simulant ON jobs (simulant, id);

CREATE TABLE simulants (
  name       TEXT PRIMARY KEY,
  data       TEXT NOT NULL CHECK (json_valid(data)),  -- material data (density_kg_m3, psd, ...)
  source     TEXT NOT NULL DEFAULT '',
  created_at REAL NOT NULL
);

CREATE TABLE measurements (
  id          INTEGER PRIMARY KEY AUTOINCREMENT,
  dataset     TEXT NOT NULL,
  simulant    TEXT REFERENCES simulants (name) ON UPDATE CASCADE ON DELETE RESTRICT,
  observable  TEXT NOT NULL,
  conditions  TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(conditions)),
  value       REAL NOT NULL,
  uncertainty REAL CHECK (uncertainty IS NULL OR uncertainty >= 0),
  unit        TEXT NOT NULL,
  source      TEXT NOT NULL DEFAULT '',
  created_at  REAL NOT NULL
);
CREATE INDEX measurements_by_dataset ON measurements (dataset, id);
CREATE INDEX measurements_by_simulant ON measurements (simulant, observable, id);
)sql",
  };
  return m;
}

}  // namespace regocal::detail
