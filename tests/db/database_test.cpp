#include <catch2/catch.hpp>

#include <csignal>
#include <sys/wait.h>
#include <unistd.h>

#include "db/database.hpp"
#include "db/run_store.hpp"
#include "db_test_support.hpp"

using namespace regocal;

namespace {

std::string pragma_text(Database& db, const std::string& pragma) {
  Statement s(db, "PRAGMA " + pragma);
  REQUIRE(s.step());
  return s.text(0);
}

std::int64_t count_rows(Database& db, const std::string& table) {
  Statement s(db, "SELECT count(*) FROM " + table);
  s.step();
  return s.int64(0);
}

}  // namespace

TEST_CASE("a new database file is migrated to the latest schema with WAL and foreign keys") {
  test::ScratchDir dir;
  const std::string path = dir.file("store.db");
  {
    Database db(path);
    CHECK(db.schema_version() == Database::latest_schema_version());
    CHECK(Database::latest_schema_version() >= 1);
    CHECK(pragma_text(db, "journal_mode") == "wal");
    CHECK(pragma_text(db, "foreign_keys") == "1");
    Statement s(db, "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name IN "
                    "('runs', 'run_claims', 'jobs', 'simulants', 'measurements')");
    s.step();
    CHECK(s.int64(0) == 5);
  }
  // Re-opening keeps the data and does not migrate again.
  {
    Database db(path);
    RunStore runs(db);
    REQUIRE(runs.insert(test::toy_canonical(test::toy_config(1.0)), json{{"distance_m", 1.0}}, 0.5));
  }
  {
    Database db(path);
    CHECK(db.schema_version() == Database::latest_schema_version());
    CHECK(count_rows(db, "runs") == 1);
    CHECK(pragma_text(db, "integrity_check") == "ok");
  }
}

TEST_CASE("a database from a newer build is refused, a missing file is not created when asked") {
  test::ScratchDir dir;
  const std::string path = dir.file("future.db");
  {
    Database db(path);
    db.exec("PRAGMA user_version = " + std::to_string(Database::latest_schema_version() + 1));
  }
  CHECK_THROWS_WITH(Database(path), Catch::Contains("newer than this build"));
  DatabaseOptions no_create;
  no_create.create = false;
  CHECK_THROWS_AS(Database(dir.file("missing.db"), no_create), DbError);
  CHECK_FALSE(std::filesystem::exists(dir.file("missing.db")));
}

TEST_CASE("errors carry SQLite's message, transactions roll back, nested ones as savepoints") {
  Database db(":memory:");
  CHECK_THROWS_WITH(Statement(db, "SELECT nope FROM runs"), Catch::Contains("no such column: nope"));
  auto insert_sim = [&](const std::string& name) {
    Statement s(db, "INSERT INTO simulants (name, data, created_at) VALUES (?, '{}', 0)");
    s.bind(1, name).run();
  };
  CHECK_THROWS_AS(db.transaction([&] {
    insert_sim("A");
    throw std::runtime_error("abort");
  }), std::runtime_error);
  CHECK(count_rows(db, "simulants") == 0);

  db.transaction([&] {
    insert_sim("B");
    try {
      db.transaction([&] {
        insert_sim("C");
        throw std::runtime_error("inner abort");
      });
    } catch (const std::runtime_error&) {
    }
    insert_sim("D");
  });
  Statement s(db, "SELECT group_concat(name, ',') FROM (SELECT name FROM simulants ORDER BY name)");
  s.step();
  CHECK(s.text(0) == "B,D");
  // A JSON column refuses malformed text (CHECK json_valid), with SQLite's message.
  CHECK_THROWS_WITH(db.exec("INSERT INTO simulants (name, data, created_at) VALUES ('E', '{bad', 0)"),
                    Catch::Contains("CHECK constraint failed"));
}

TEST_CASE("a process killed inside a write transaction leaves no partial row") {
  test::ScratchDir dir;
  const std::string path = dir.file("crash.db");
  { Database db(path); }
  pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    Database db(path);
    RunStore runs(db);
    db.transaction([&] {
      runs.insert(test::toy_canonical(test::toy_config(2.0)), json{{"distance_m", 2.0}}, 1.0);
      raise(SIGKILL);  // dies with the row written into the open transaction
    });
    _exit(0);
  }
  int status = 0;
  waitpid(child, &status, 0);
  REQUIRE(WIFSIGNALED(status));
  CHECK(WTERMSIG(status) == SIGKILL);
  Database db(path);
  CHECK(count_rows(db, "runs") == 0);
  CHECK(pragma_text(db, "integrity_check") == "ok");
  // The store is still writable after the crash (no stale lock).
  RunStore runs(db);
  CHECK(runs.insert(test::toy_canonical(test::toy_config(2.0)), json{{"distance_m", 2.0}}, 1.0));
}

TEST_CASE("times parse from ISO 8601 UTC or Unix seconds and print back") {
  CHECK(parse_time_s("since", "1970-01-02") == Approx(86400.0).margin(1e-9));
  CHECK(parse_time_s("since", "2024-05-01T12:00:00Z") == Approx(1714564800.0).margin(1e-6));
  CHECK(parse_time_s("since", "2024-05-01T12:00:00.250") == Approx(1714564800.25).margin(1e-6));
  CHECK(parse_time_s("since", "1714564800.5") == Approx(1714564800.5).margin(1e-9));
  CHECK(iso8601_utc(1714564800.25) == "2024-05-01T12:00:00.250Z");
  CHECK_THROWS_WITH(parse_time_s("--since", "yesterday"), Catch::Contains("--since"));
}
