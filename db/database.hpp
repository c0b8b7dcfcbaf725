#pragma once
// One SQLite connection to the regocal store, with the schema migrated to the current version.
//
// Concurrency model (read this before sharing a Database):
//  - Threads: a Database is ONE connection guarded by a recursive mutex. Share one Database between
//    the threads of a process; every Statement holds the mutex for its whole life and every
//    transaction() holds it until commit, so statements of two threads never interleave on the
//    connection. Opening several Database objects on one file (e.g. one per thread) is also safe:
//    they are then separate connections and coordinate like separate processes.
//  - Processes: any number of processes may open the same file. WAL mode lets readers run beside
//    the single writer; writers queue on SQLite's file lock, waiting up to busy_timeout_s.
//    Write transactions start with BEGIN IMMEDIATE so a writer takes the lock up front and never
//    fails half-way with SQLITE_BUSY after having read a stale snapshot.
//  - Never use a Database across fork(): open a new one in the child.
//
// Schema: PRAGMA user_version is the schema version; forward migrations (db/schema.cpp) run on
// open, one transaction each, so a crash mid-migration leaves the previous version intact. A file
// whose version is newer than this build knows is refused rather than misread.
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>

struct sqlite3;
struct sqlite3_stmt;

namespace regocal {

// Any SQLite failure; the message carries SQLite's own error text and, where known, the SQL.
class DbError : public std::runtime_error {
 public:
  DbError(int code, const std::string& message) : std::runtime_error(message), code_(code) {}
  int code() const { return code_; }  // SQLite extended result code

 private:
  int code_;
};

struct DatabaseOptions {
  bool create = true;             // false: a missing file is an error instead of a new empty store
  double busy_timeout_s = 30.0;   // how long a writer waits for another connection's lock
};

class Database {
 public:
  // `path` is a file name or ":memory:". Opens, enables WAL and foreign keys, then migrates.
  explicit Database(const std::string& path, const DatabaseOptions& options = {});
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  // Runs one or more SQL statements without results (DDL, PRAGMAs).
  void exec(const std::string& sql);

  // Runs `f()` inside a write transaction (BEGIN IMMEDIATE ... COMMIT); rolls back and rethrows
  // if `f` throws. Nested calls become savepoints, so a store method that opens a transaction can
  // be called from inside a larger one and both commit or roll back together.
  template <class F>
  auto transaction(F&& f) -> decltype(f()) {
    TransactionGuard guard(*this);
    if constexpr (std::is_void_v<decltype(f())>) {
      f();
      guard.commit();
    } else {
      auto r = f();
      guard.commit();
      return r;
    }
  }

  int schema_version();                 // PRAGMA user_version
  static int latest_schema_version();   // what this build migrates to
  std::int64_t last_insert_rowid();
  int changes();                        // rows changed by the last statement
  const std::string& path() const { return path_; }

  // Holds the connection for the caller (recursive). Statement and transaction() take it already.
  std::unique_lock<std::recursive_mutex> lock() { return std::unique_lock<std::recursive_mutex>(mutex_); }
  sqlite3* handle() { return db_; }

 private:
  class TransactionGuard {
   public:
    explicit TransactionGuard(Database& db);
    ~TransactionGuard();
    void commit();

   private:
    Database& db_;
    std::unique_lock<std::recursive_mutex> lock_;
    int depth_;
    bool done_ = false;
  };

  void migrate();

  sqlite3* db_ = nullptr;
  std::string path_;
  std::recursive_mutex mutex_;
  int tx_depth_ = 0;
};

// RAII prepared statement. Parameters are 1-based (as in SQLite), columns 0-based. Holds the
// connection's mutex from construction to destruction: keep statements short-lived.
class Statement {
 public:
  Statement(Database& db, std::string_view sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int index, std::int64_t value);
  Statement& bind(int index, int value) { return bind(index, static_cast<std::int64_t>(value)); }
  Statement& bind(int index, double value);
  Statement& bind(int index, std::string_view value);
  Statement& bind(int index, const std::string& value) { return bind(index, std::string_view(value)); }
  Statement& bind(int index, const char* value) { return bind(index, std::string_view(value)); }
  Statement& bind_null(int index);
  template <class T>
  Statement& bind(int index, const std::optional<T>& value) {
    return value ? bind(index, *value) : bind_null(index);
  }

  // Advances to the next row: true while a row is available, false when done.
  bool step();
  // Steps to completion (for statements without result rows).
  void run();
  void reset();  // for re-execution with new bindings

  bool is_null(int column) const;
  std::int64_t int64(int column) const;
  double real(int column) const;
  std::string text(int column) const;
  std::optional<std::string> optional_text(int column) const;
  std::optional<double> optional_real(int column) const;
  std::optional<std::int64_t> optional_int64(int column) const;

 private:
  Database& db_;
  std::unique_lock<std::recursive_mutex> lock_;
  sqlite3_stmt* stmt_ = nullptr;
  std::string sql_;
};

// Current wall-clock time as Unix seconds (UTC), the unit of every *_at timestamp in the store.
double unix_now_s();
// "2024-05-01T12:00:00.250Z" for a Unix time in seconds.
std::string iso8601_utc(double unix_s);
// Parses "2024-05-01", "2024-05-01T12:00:00[.fff][Z]" (UTC) or a plain number of Unix seconds;
// throws ConfigError naming `field` otherwise.
double parse_time_s(const std::string& field, const std::string& text);

}  // namespace regocal
