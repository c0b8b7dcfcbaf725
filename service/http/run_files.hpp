#pragma once
// The engine's output files of the runs `regocal serve` simulates (particles and walls VTK, CSV,
// SVG; which ones depends on the experiment and its `output` section), kept one directory per run
// under a files root beside the database:
//
//   <root>/<run key>/particles.vtk, walls.vtk, particles.csv, ...     (root: <db path>.files)
//
// Only cache misses simulate, so only they write files. A run writes into
// <root>/.partial-<pid>-<key>/ and the directory is renamed to <root>/<key> once the run's row is
// stored (CachedEvaluatorOptions::after_store), so a cancelled, failed or killed run never leaves
// a half directory under a run key; partial directories of processes that are gone are removed
// when a server starts. The cache key does not change: the output directory is not part of a
// run's canonical form. A run stored before the server kept files, with files off
// (serve --no-run-files) or by another command (regocal calibrate, diagnose) has none.
//
// Routes (read-only, no token): GET /v1/simulations/{key}/files lists a run's files,
// GET /v1/simulations/{key}/files/{path} downloads one (docs/service.md, "Run files").
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "db/database.hpp"
#include "service/http/router.hpp"

namespace regocal::http {

struct RunFile {
  std::string name;              // relative to the run's directory, '/'-separated ("particles.vtk")
  std::uintmax_t size_bytes = 0;
};

class RunFiles {
 public:
  // `root` empty: no files are kept (every method is then a no-op or finds nothing).
  explicit RunFiles(std::string root = {}) : root_(std::move(root)) {}
  static std::string default_root(const std::string& db_path) { return db_path + ".files"; }

  bool enabled() const { return !root_.empty(); }
  const std::string& root() const { return root_; }

  // A fresh, empty directory for the run of `key` to write into (any leftover of this process for
  // the key is removed first; the root is created when missing); "" when files are off or the
  // directory cannot be made (logged to stderr: the run then goes on without files).
  std::string begin(const std::string& key) const noexcept;
  // The run is stored: its partial directory becomes <root>/<key> (an older directory of the key
  // is replaced). Does nothing when no partial directory exists. Never throws: a failure is logged
  // to stderr and leaves the run without files.
  void commit(const std::string& key) const noexcept;
  // The run was not stored: its partial directory goes. Never throws.
  void discard(const std::string& key) const noexcept;
  // Partial directories of processes that are gone (a server killed mid-run). Never throws.
  void remove_stale_partials() const noexcept;

  // The run's files, sorted by name; nullopt when the run has no directory.
  std::optional<std::vector<RunFile>> list(const std::string& key) const;
  // The file `name` (as list() gives it) of the run `key`, after checking that `name` stays in the
  // run's directory: HttpError 400 on field "path" for '..', '.', empty segments, absolute paths,
  // backslashes or NUL; 404 when there is no such file.
  std::string file_path(const std::string& key, const std::string& name) const;

 private:
  std::string partial_dir(const std::string& key) const;
  std::string root_;
};

// Resolves a run key or a unique prefix of >= 6 lower-case hex digits, as GET /v1/runs/{key} does:
// 400 on field "key" for a malformed or ambiguous key, 404 when no run has it.
std::string resolve_run_key(Database& db, const std::string& key_or_prefix);

// Registers GET /v1/simulations/{key}/files and GET /v1/simulations/{key}/files/{path} (read-only).
// `with_database` lends a connection for one request.
using WithDatabase = std::function<void(const std::function<void(Database&)>&)>;
void add_run_file_routes(Router& router, const RunFiles& files, WithDatabase with_database);

}  // namespace regocal::http
