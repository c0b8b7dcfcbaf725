#include "db/database.hpp"

#include <sqlite3.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <thread>

#include "db/schema.hpp"
#include "engine/config/config_reader.hpp"

namespace regocal {

namespace {

[[noreturn]] void fail(sqlite3* db, int rc, const std::string& what) {
  std::string msg = db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  throw DbError(db ? sqlite3_extended_errcode(db) : rc, "sqlite: " + msg + " (" + what + ")");
}

}  // namespace

Database::Database(const std::string& path, const DatabaseOptions& options) : path_(path) {
  if (!options.create && path != ":memory:" && path.rfind("file:", 0) != 0 && !std::filesystem::exists(path)) {
    throw DbError(SQLITE_CANTOPEN, "no database at '" + path + "' (the file does not exist)");
  }
  int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_FULLMUTEX;
  if (options.create) flags |= SQLITE_OPEN_CREATE;
  int rc = sqlite3_open_v2(path.c_str(), &db_, flags, nullptr);
  if (rc != SQLITE_OK) {
    std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
    sqlite3_close(db_);
    db_ = nullptr;
    throw DbError(rc, "sqlite: cannot open database '" + path + "': " + msg);
  }
  try {
    sqlite3_extended_result_codes(db_, 1);
    sqlite3_busy_timeout(db_, static_cast<int>(std::lround(options.busy_timeout_s * 1000.0)));
    exec("PRAGMA foreign_keys = ON");
    // Switching to WAL needs a moment of exclusive access; when several processes open a fresh
    // file at once the switch can report BUSY without consulting the busy handler, so retry it
    // for as long as the busy timeout allows. The mode is persistent in the file once set.
    auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(options.busy_timeout_s);
    for (;;) {
      try {
        Statement s(*this, "PRAGMA journal_mode = WAL");
        s.step();
        break;
      } catch (const DbError& e) {
        if ((e.code() & 0xff) != SQLITE_BUSY && (e.code() & 0xff) != SQLITE_LOCKED) throw;
        if (std::chrono::steady_clock::now() > deadline) throw;
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    }
    // FULL: every commit is on disk before it returns, so a finished evaluation survives power
    // loss too (NORMAL survives a killed process only). Measured on this machine's ext4 disk: 2.4
    // ms per commit against 0.6 ms for NORMAL (docs/service.md), nothing next to a DEM evaluation.
    exec("PRAGMA synchronous = FULL");
    migrate();
  } catch (...) {
    sqlite3_close_v2(db_);
    db_ = nullptr;
    throw;
  }
}

Database::~Database() {
  if (db_) sqlite3_close_v2(db_);
}

void Database::exec(const std::string& sql) {
  auto guard = lock();
  char* err = nullptr;
  int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string msg = err ? err : sqlite3_errstr(rc);
    sqlite3_free(err);
    std::string head = sql.substr(0, 120);
    throw DbError(sqlite3_extended_errcode(db_), "sqlite: " + msg + " (in: " + head + ")");
  }
}

int Database::schema_version() {
  Statement s(*this, "PRAGMA user_version");
  s.step();
  return static_cast<int>(s.int64(0));
}

int Database::latest_schema_version() { return static_cast<int>(detail::schema_migrations().size()); }

std::int64_t Database::last_insert_rowid() {
  auto guard = lock();
  return sqlite3_last_insert_rowid(db_);
}

int Database::changes() {
  auto guard = lock();
  return sqlite3_changes(db_);
}

void Database::migrate() {
  const auto& migrations = detail::schema_migrations();
  const int latest = static_cast<int>(migrations.size());
  auto check = [&](int v) {
    if (v > latest) {
      throw DbError(SQLITE_ERROR, "database '" + path_ + "' has schema version " + std::to_string(v) +
                                      ", newer than this build supports (" + std::to_string(latest) +
                                      "); upgrade regocal");
    }
  };
  int v = schema_version();
  check(v);
  // One transaction per migration; the version is re-read under the write lock because another
  // process may have migrated the file since we looked.
  while (v < latest) {
    v = transaction([&] {
      int now = schema_version();
      check(now);
      if (now >= latest) return now;
      exec(migrations[now]);
      exec("PRAGMA user_version = " + std::to_string(now + 1));
      return now + 1;
    });
  }
}

Database::TransactionGuard::TransactionGuard(Database& db) : db_(db), lock_(db.mutex_), depth_(db.tx_depth_) {
  if (depth_ == 0) {
    db_.exec("BEGIN IMMEDIATE");
  } else {
    db_.exec("SAVEPOINT regocal_sp" + std::to_string(depth_));
  }
  ++db_.tx_depth_;
}

void Database::TransactionGuard::commit() {
  if (depth_ == 0) {
    db_.exec("COMMIT");
  } else {
    db_.exec("RELEASE regocal_sp" + std::to_string(depth_));
  }
  done_ = true;
  --db_.tx_depth_;
}

Database::TransactionGuard::~TransactionGuard() {
  if (done_) return;
  try {
    if (depth_ == 0) {
      db_.exec("ROLLBACK");
    } else {
      std::string sp = "regocal_sp" + std::to_string(depth_);
      db_.exec("ROLLBACK TO " + sp + "; RELEASE " + sp);
    }
  } catch (...) {
    // A failed COMMIT may already have rolled back; nothing more can be done here.
  }
  --db_.tx_depth_;
}

Statement::Statement(Database& db, std::string_view sql) : db_(db), lock_(db.lock()), sql_(sql) {
  int rc = sqlite3_prepare_v2(db_.handle(), sql_.data(), static_cast<int>(sql_.size()), &stmt_, nullptr);
  if (rc != SQLITE_OK) fail(db_.handle(), rc, "preparing: " + sql_.substr(0, 200));
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

Statement& Statement::bind(int index, std::int64_t value) {
  int rc = sqlite3_bind_int64(stmt_, index, value);
  if (rc != SQLITE_OK) fail(db_.handle(), rc, "binding parameter " + std::to_string(index));
  return *this;
}

Statement& Statement::bind(int index, double value) {
  int rc = sqlite3_bind_double(stmt_, index, value);
  if (rc != SQLITE_OK) fail(db_.handle(), rc, "binding parameter " + std::to_string(index));
  return *this;
}

Statement& Statement::bind(int index, std::string_view value) {
  int rc = sqlite3_bind_text64(stmt_, index, value.data(), value.size(), SQLITE_TRANSIENT, SQLITE_UTF8);
  if (rc != SQLITE_OK) fail(db_.handle(), rc, "binding parameter " + std::to_string(index));
  return *this;
}

Statement& Statement::bind_null(int index) {
  int rc = sqlite3_bind_null(stmt_, index);
  if (rc != SQLITE_OK) fail(db_.handle(), rc, "binding parameter " + std::to_string(index));
  return *this;
}

bool Statement::step() {
  int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  fail(db_.handle(), rc, "in: " + sql_.substr(0, 200));
}

void Statement::run() {
  while (step()) {
  }
}

void Statement::reset() {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}

bool Statement::is_null(int column) const { return sqlite3_column_type(stmt_, column) == SQLITE_NULL; }
std::int64_t Statement::int64(int column) const { return sqlite3_column_int64(stmt_, column); }
double Statement::real(int column) const { return sqlite3_column_double(stmt_, column); }

std::string Statement::text(int column) const {
  const unsigned char* p = sqlite3_column_text(stmt_, column);
  if (!p) return {};
  return std::string(reinterpret_cast<const char*>(p), static_cast<size_t>(sqlite3_column_bytes(stmt_, column)));
}

std::optional<std::string> Statement::optional_text(int column) const {
  if (is_null(column)) return std::nullopt;
  return text(column);
}

std::optional<double> Statement::optional_real(int column) const {
  if (is_null(column)) return std::nullopt;
  return real(column);
}

std::optional<std::int64_t> Statement::optional_int64(int column) const {
  if (is_null(column)) return std::nullopt;
  return int64(column);
}

double unix_now_s() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

std::string iso8601_utc(double unix_s) {
  double whole = std::floor(unix_s);
  auto ms = static_cast<int>(std::lround((unix_s - whole) * 1000.0));
  if (ms >= 1000) {
    whole += 1.0;
    ms -= 1000;
  }
  std::time_t t = static_cast<std::time_t>(whole);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1,
                tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return buf;
}

double parse_time_s(const std::string& field, const std::string& text) {
  // Plain Unix seconds.
  {
    char* end = nullptr;
    double v = std::strtod(text.c_str(), &end);
    if (!text.empty() && end == text.c_str() + text.size() && std::isfinite(v)) return v;
  }
  int y = 0, mo = 0, d = 0, h = 0, mi = 0, n = 0;
  double sec = 0.0;
  bool ok = false;
  if (std::sscanf(text.c_str(), "%4d-%2d-%2d%n", &y, &mo, &d, &n) == 3 && n == 10) {
    std::string rest = text.substr(10);
    if (rest.empty()) {
      ok = true;
    } else if ((rest[0] == 'T' || rest[0] == ' ')) {
      int m = 0;
      if (std::sscanf(rest.c_str() + 1, "%2d:%2d:%lf%n", &h, &mi, &sec, &m) == 3) {
        std::string tail = rest.substr(1 + static_cast<size_t>(m));
        ok = tail.empty() || tail == "Z";
      }
    }
  }
  if (!ok || mo < 1 || mo > 12 || d < 1 || d > 31 || h < 0 || h > 23 || mi < 0 || mi > 59 || sec < 0 || sec >= 61) {
    throw ConfigError(field, "'" + text + "' is not a time; use Unix seconds or UTC 'YYYY-MM-DD[THH:MM:SS[.fff]Z]'");
  }
  std::tm tm{};
  tm.tm_year = y - 1900;
  tm.tm_mon = mo - 1;
  tm.tm_mday = d;
  tm.tm_hour = h;
  tm.tm_min = mi;
  tm.tm_sec = 0;
  return static_cast<double>(timegm(&tm)) + sec;
}

}  // namespace regocal
