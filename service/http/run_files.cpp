#include "service/http/run_files.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <system_error>

#include "db/owner.hpp"
#include "db/run_store.hpp"
#include "service/http/errors.hpp"

namespace regocal::http {

namespace fs = std::filesystem;

namespace {

constexpr const char* kPartialPrefix = ".partial-";

// "<pid>.<start>" of this process: a partial directory names its writer, so a later server can
// tell a dead writer's leftovers from a live one's work (a reused pid has another start time).
std::string writer_tag() {
  const detail::ProcessIdentity me = detail::this_process();
  return std::to_string(me.pid) + "." + me.start;
}

// The writer of a partial directory named ".partial-<pid>.<start>-<key>", if the name is one.
std::optional<detail::ProcessIdentity> partial_writer(const std::string& name) {
  if (name.rfind(kPartialPrefix, 0) != 0) return std::nullopt;
  const std::string rest = name.substr(std::string(kPartialPrefix).size());
  const auto dot = rest.find('.');
  const auto dash = rest.find('-');
  if (dot == std::string::npos || dash == std::string::npos || dot > dash) return std::nullopt;
  detail::ProcessIdentity p;
  p.host = detail::this_process().host;
  try {
    p.pid = std::stol(rest.substr(0, dot));
  } catch (const std::exception&) {
    return std::nullopt;
  }
  p.start = rest.substr(dot + 1, dash - dot - 1);
  return p;
}

// A file name as list() gives it: '/'-separated segments, none empty, '.' or '..', no backslash
// or NUL. Anything else would name a file outside the run's directory (or none of its files).
void check_file_name(const std::string& name) {
  auto refuse = [&](const std::string& why) {
    throw HttpError(400, "path", why + "; give a file name as GET /v1/simulations/{key}/files lists it (e.g. particles.vtk)");
  };
  if (name.empty()) refuse("is empty");
  if (name.find('\0') != std::string::npos) refuse("holds a NUL byte");
  if (name.find('\\') != std::string::npos) refuse("holds a backslash");
  if (name.front() == '/') refuse("is an absolute path");
  std::size_t start = 0;
  while (start <= name.size()) {
    std::size_t end = name.find('/', start);
    if (end == std::string::npos) end = name.size();
    const std::string segment = name.substr(start, end - start);
    if (segment.empty()) refuse("has an empty segment ('//' or a trailing '/')");
    if (segment == "." || segment == "..") refuse("has a '" + segment + "' segment: it may not leave the run's directory");
    start = end + 1;
  }
}

// Percent-encodes a relative file name for a URL, keeping '/' and the unreserved characters.
std::string url_path(const std::string& name) {
  static const char* hex = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : name) {
    if (std::isalnum(c) || c == '-' || c == '.' || c == '_' || c == '~' || c == '/') {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += hex[c >> 4];
      out += hex[c & 15];
    }
  }
  return out;
}

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

std::string RunFiles::partial_dir(const std::string& key) const {
  return (fs::path(root_) / (kPartialPrefix + writer_tag() + "-" + key)).string();
}

std::string RunFiles::begin(const std::string& key) const noexcept {
  if (!enabled()) return {};
  try {
    const std::string dir = partial_dir(key);
    fs::remove_all(dir);  // a leftover of an earlier attempt of this process at the key
    fs::create_directories(dir);
    return dir;
  } catch (const std::exception& e) {
    // The run still runs and is stored, without files: they are an extra, the result is the product.
    std::cerr << "regocal serve: run " << key << " keeps no files: " << e.what() << "\n";
    return {};
  }
}

void RunFiles::commit(const std::string& key) const noexcept {
  if (!enabled()) return;
  try {
    const fs::path from = partial_dir(key);
    if (!fs::is_directory(from)) return;
    const fs::path to = fs::path(root_) / key;
    // An older directory of the key (its row was removed from the store and the run simulated
    // again) makes way: the new one holds the files of the run that is now stored.
    if (fs::exists(to)) fs::remove_all(to);
    fs::rename(from, to);
  } catch (const std::exception& e) {
    std::cerr << "regocal serve: could not keep the files of run " << key << " (it is stored without them): " << e.what() << "\n";
    discard(key);
  }
}

void RunFiles::discard(const std::string& key) const noexcept {
  if (!enabled()) return;
  std::error_code ec;
  fs::remove_all(partial_dir(key), ec);
  if (ec) std::cerr << "regocal serve: could not remove the partial files of run " << key << ": " << ec.message() << "\n";
}

void RunFiles::remove_stale_partials() const noexcept {
  if (!enabled()) return;
  std::error_code ec;
  if (!fs::is_directory(root_, ec)) return;
  for (const auto& entry : fs::directory_iterator(root_, ec)) {
    const std::string name = entry.path().filename().string();
    const auto writer = partial_writer(name);
    if (!writer || !detail::process_is_gone(*writer)) continue;
    std::error_code rm;
    fs::remove_all(entry.path(), rm);
    if (rm) std::cerr << "regocal serve: could not remove " << name << " under the run files: " << rm.message() << "\n";
  }
}

std::optional<std::vector<RunFile>> RunFiles::list(const std::string& key) const {
  if (!enabled()) return std::nullopt;
  const fs::path dir = fs::path(root_) / key;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return std::nullopt;
  std::vector<RunFile> out;
  for (auto it = fs::recursive_directory_iterator(dir); it != fs::recursive_directory_iterator(); ++it) {
    // Regular files only; a symbolic link (the engine writes none) is not followed or listed.
    if (!fs::is_regular_file(it->symlink_status())) continue;
    out.push_back({fs::relative(it->path(), dir).generic_string(), it->file_size()});
  }
  std::sort(out.begin(), out.end(), [](const RunFile& a, const RunFile& b) { return a.name < b.name; });
  return out;
}

std::string RunFiles::file_path(const std::string& key, const std::string& name) const {
  check_file_name(name);
  const fs::path dir = fs::path(root_) / key;
  const fs::path file = dir / name;
  std::error_code ec;
  if (!enabled() || !fs::is_regular_file(fs::symlink_status(file, ec))) {
    throw HttpError(404, "path", "run " + key + " has no file '" + name + "'; GET /v1/simulations/" + key + "/files lists its files");
  }
  // Belt and braces: the resolved file is inside the run's resolved directory.
  const std::string base = fs::canonical(dir).string() + "/";
  if (fs::canonical(file).string().rfind(base, 0) != 0) throw HttpError(400, "path", "leaves the run's directory");
  return file.string();
}

std::string resolve_run_key(Database& db, const std::string& key) {
  const bool hex = !key.empty() && std::all_of(key.begin(), key.end(), [](char c) {
    return std::isxdigit(static_cast<unsigned char>(c)) && !std::isupper(static_cast<unsigned char>(c));
  });
  if (!hex || key.size() < 6 || key.size() > 64) {
    throw HttpError(400, "key", "must be a run key (64 lower-case hex digits) or a unique prefix of at least 6 of them");
  }
  auto keys = RunStore(db).keys_with_prefix(key, 2);
  if (keys.empty()) {
    throw HttpError(404, "key", "no stored run with key '" + key + "' (a replicate set's key is not a stored run: its seeds' runs are, "
                                "under result.replicates.keys)");
  }
  if (keys.size() > 1 && keys[0] != key) throw HttpError(400, "key", "'" + key + "' matches several runs; give more digits");
  return keys[0];
}

namespace {

// Why a stored run lists no files.
std::string no_files_note(const RunFiles& files) {
  if (!files.enabled()) return "this server keeps no run files (it was started with --no-run-files)";
  return "no files were kept for this run: it was stored before the server kept run files, while files were off "
         "(serve --no-run-files), or by a command that keeps none (regocal calibrate, regocal diagnose)";
}

void list_files(const RunFiles& files, const WithDatabase& with_database, const Request& r, httplib::Response& res) {
  Query(r.http, {});
  std::string key;
  with_database([&](Database& db) { key = resolve_run_key(db, r.path.at("key")); });
  const auto listed = files.list(key);
  json out = json::array();
  std::uintmax_t total = 0;
  for (const RunFile& f : listed.value_or(std::vector<RunFile>{})) {
    out.push_back({{"name", f.name}, {"size_bytes", f.size_bytes}, {"url", "/v1/simulations/" + key + "/files/" + url_path(f.name)}});
    total += f.size_bytes;
  }
  send_json(res, 200, {{"key", key}, {"files", out}, {"total_bytes", total}, {"note", out.empty() ? json(no_files_note(files)) : json(nullptr)}});
}

void get_file(const RunFiles& files, const WithDatabase& with_database, const Request& r, httplib::Response& res) {
  Query(r.http, {});
  const std::string& name = r.path.at("path");
  check_file_name(name);  // before the key: a path that tries to leave is refused whatever the key
  std::string key;
  with_database([&](Database& db) { key = resolve_run_key(db, r.path.at("key")); });
  if (!files.enabled()) throw HttpError(404, "path", no_files_note(files));
  std::ifstream in(files.file_path(key, name), std::ios::binary);
  std::ostringstream body;
  body << in.rdbuf();
  if (!in) throw std::runtime_error("cannot read run file " + key + "/" + name);
  res.status = 200;
  res.set_header("X-Content-Type-Options", "nosniff");
  std::string download = key.substr(0, 12) + "-" + name;
  std::replace(download.begin(), download.end(), '/', '_');
  if (ends_with(name, ".svg")) {
    // Opened on its own, an SVG is a document: it may style itself, nothing else (as job plots).
    res.set_header("Content-Security-Policy", "default-src 'none'; style-src 'unsafe-inline'");
    res.set_content(body.str(), "image/svg+xml");
    return;
  }
  res.set_header("Content-Disposition", "attachment; filename=\"" + download + "\"");
  const char* type = ends_with(name, ".csv") ? "text/csv; charset=utf-8" : ends_with(name, ".json") ? "application/json" : "application/octet-stream";
  res.set_content(body.str(), type);
}

}  // namespace

void add_run_file_routes(Router& router, const RunFiles& files, WithDatabase with_database) {
  router.add("GET", "/v1/simulations/{key}/files", false,
             [&files, with_database](const Request& r, httplib::Response& res) { list_files(files, with_database, r, res); });
  router.add("GET", "/v1/simulations/{key}/files/{path...}", false,
             [&files, with_database](const Request& r, httplib::Response& res) { get_file(files, with_database, r, res); });
}

}  // namespace regocal::http
