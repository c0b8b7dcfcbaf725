// `regocal runs list|show|export`: browse and export the run cache.
#include <cstdlib>
#include <fstream>
#include <iostream>

#include "db/database.hpp"
#include "db/run_store.hpp"
#include "service/cli/command.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage =
    "runs list|show KEY|export --db FILE [--experiment E] [--simulant S] [--engine-version V] "
    "[--since T] [--until T] [--param dotted.key=min:max]... [--limit N] [--after CURSOR] [--full] "
    "[--input FIELD]... [--result FIELD]... [--out FILE.csv]";

int run_runs(const Args& args) {
  ArgParser p(args);
  auto db_path = p.option("db");
  RunQuery q;
  q.experiment = p.option("experiment");
  q.simulant = p.option("simulant");
  q.engine_version = p.option("engine-version");
  if (auto t = p.option("since")) q.created_from_s = parse_time_s("--since", *t);
  if (auto t = p.option("until")) q.created_until_s = parse_time_s("--until", *t);
  for (const auto& s : p.options("param")) q.params.push_back(parse_param_range(s));
  std::optional<int> limit;
  if (auto l = p.option("limit")) {
    char* end = nullptr;
    long v = std::strtol(l->c_str(), &end, 10);
    if (l->empty() || end != l->c_str() + l->size() || v < 1 || v > 10000) {
      throw UsageError("--limit must be an integer in [1, 10000], got '" + *l + "'");
    }
    limit = static_cast<int>(v);
  }
  q.after = p.option("after");
  const bool full = p.flag("full");
  CsvColumns columns{p.options("input"), p.options("result")};
  auto out_path = p.option("out");
  auto pos = p.positionals();

  if (pos.empty()) throw UsageError("missing subcommand: list, show or export");
  const std::string sub = pos[0];
  if (sub != "list" && sub != "show" && sub != "export") throw UsageError("unknown subcommand '" + sub + "'");
  if (!db_path) throw UsageError("--db FILE is required");
  if (sub == "show" ? pos.size() != 2 : pos.size() != 1) {
    throw UsageError(sub == "show" ? "show takes exactly one KEY" : sub + " takes no positional arguments");
  }

  DatabaseOptions options;
  options.create = false;  // browsing never creates an empty store by accident
  Database db(*db_path, options);
  RunStore store(db);

  if (sub == "show") {
    // A unique prefix of a key is enough, as with git hashes.
    const std::string& prefix = pos[1];
    auto keys = store.keys_with_prefix(prefix, 2);
    if (keys.empty()) throw ConfigError("KEY", "no run with key '" + prefix + "' in " + *db_path);
    if (keys.size() > 1 && keys[0] != prefix) throw ConfigError("KEY", "'" + prefix + "' matches several runs; give more characters");
    auto run = store.lookup(keys[0]);
    std::cout << run->to_json(true).dump(2) << "\n";
    return 0;
  }

  if (sub == "export") {
    std::optional<std::size_t> max_rows;  // export is unbounded unless --limit is given
    if (limit) max_rows = static_cast<std::size_t>(*limit);
    std::size_t n = 0;
    if (out_path) {
      std::ofstream f(*out_path, std::ios::binary);
      if (!f) throw ConfigError("--out", "cannot write '" + *out_path + "'");
      n = export_csv(store, q, columns, f, max_rows);
      f.close();
      if (!f) throw ConfigError("--out", "writing '" + *out_path + "' failed");
      std::cerr << "exported " << n << " runs to " << *out_path << "\n";
    } else {
      n = export_csv(store, q, columns, std::cout, max_rows);
    }
    return 0;
  }

  // list: one JSON object per line, newest first; the cursor for the next page goes to stderr so
  // stdout stays pure JSON lines.
  q.limit = static_cast<std::size_t>(limit.value_or(100));
  q.with_json = full;
  RunPage page = store.query(q);
  for (const auto& r : page.runs) std::cout << r.to_json(full).dump() << "\n";
  if (page.next) std::cerr << "more runs: --after " << *page.next << "\n";
  return 0;
}

const Command runs_command("runs", kUsage, run_runs);

}  // namespace

}  // namespace regocal::cli
