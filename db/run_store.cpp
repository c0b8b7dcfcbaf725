#include "db/run_store.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <ostream>
#include <variant>

namespace regocal {

namespace {

constexpr std::size_t kMaxPage = 10000;

// One step of a dotted field path: an object member or an array index.
using PathPart = std::variant<std::string, std::size_t>;

std::vector<PathPart> parse_field(const std::string& field_name, const std::string& field) {
  if (field.empty()) throw ConfigError(field_name, "empty field path");
  std::vector<PathPart> parts;
  std::string prev_member;
  size_t i = 0;
  while (i <= field.size()) {
    size_t dot = field.find('.', i);
    if (dot == std::string::npos) dot = field.size();
    std::string seg = field.substr(i, dot - i);
    size_t br = seg.find('[');
    std::string name = seg.substr(0, br);
    if (name.empty() || name.find('"') != std::string::npos || name.find(']') != std::string::npos) {
      throw ConfigError(field_name, "'" + field + "' is not a dotted field path like a.b[0].c");
    }
    // Pairs are stored under their canonical (sorted) name; accept either order.
    if (prev_member == "pairs" && std::count(name.begin(), name.end(), '-') == 1 && name.front() != '-' &&
        name.back() != '-') {
      auto [a, b] = split_pair_name(field_name, name);
      name = canonical_pair_name(a, b);
    }
    parts.emplace_back(name);
    prev_member = name;
    while (br != std::string::npos) {
      size_t close = seg.find(']', br);
      std::string digits = close == std::string::npos ? "" : seg.substr(br + 1, close - br - 1);
      std::size_t idx = 0;
      auto [p, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), idx);
      if (digits.empty() || ec != std::errc() || p != digits.data() + digits.size()) {
        throw ConfigError(field_name, "'" + field + "': array index must be [N] with N >= 0");
      }
      parts.emplace_back(idx);
      br = close + 1 < seg.size() ? close + 1 : std::string::npos;
      if (br != std::string::npos && seg[br] != '[') {
        throw ConfigError(field_name, "'" + field + "' is not a dotted field path like a.b[0].c");
      }
    }
    i = dot + 1;
  }
  return parts;
}

// SQLite JSON path: every member quoted, so names with '-' or digits need no special casing.
std::string sqlite_path(const std::vector<PathPart>& parts) {
  std::string p = "$";
  for (const auto& part : parts) {
    if (const auto* s = std::get_if<std::string>(&part)) {
      p.append(".\"").append(*s).append("\"");
    } else {
      p.append("[").append(std::to_string(std::get<std::size_t>(part))).append("]");
    }
  }
  return p;
}

const json* find_path(const json& root, const std::vector<PathPart>& parts) {
  const json* node = &root;
  for (const auto& part : parts) {
    if (const auto* s = std::get_if<std::string>(&part)) {
      if (!node->is_object()) return nullptr;
      auto it = node->find(*s);
      if (it == node->end()) return nullptr;
      node = &*it;
    } else {
      std::size_t idx = std::get<std::size_t>(part);
      if (!node->is_array() || idx >= node->size()) return nullptr;
      node = &(*node)[idx];
    }
  }
  return node;
}

std::string format_double(double v) {
  char buf[64];
  auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, p);
}

std::string make_cursor(const StoredRun& r) { return format_double(r.created_at_s) + "_" + r.key; }

std::pair<double, std::string> parse_cursor(const std::string& c) {
  auto us = c.rfind('_');
  double t = 0.0;
  if (us != std::string::npos && us > 0) {
    auto [p, ec] = std::from_chars(c.data(), c.data() + us, t);
    if (ec == std::errc() && p == c.data() + us && us + 1 < c.size()) return {t, c.substr(us + 1)};
  }
  throw ConfigError("after", "'" + c + "' is not a cursor returned by a previous page");
}

using Bound = std::variant<std::string, double, std::int64_t>;

// WHERE clause and its parameters for the filters of a query (no paging).
std::string where_clause(const RunQuery& q, std::vector<Bound>& binds) {
  std::string w = " WHERE 1";
  if (q.experiment) {
    w += " AND experiment = ?";
    binds.emplace_back(*q.experiment);
  }
  if (q.simulant) {
    w += " AND simulant = ?";
    binds.emplace_back(*q.simulant);
  }
  if (q.engine_version) {
    w += " AND engine_version = ?";
    binds.emplace_back(*q.engine_version);
  }
  if (q.created_from_s) {
    w += " AND created_at >= ?";
    binds.emplace_back(*q.created_from_s);
  }
  if (q.created_until_s) {
    w += " AND created_at < ?";
    binds.emplace_back(*q.created_until_s);
  }
  for (const auto& p : q.params) {
    if (std::isnan(p.min) || std::isnan(p.max) || p.min > p.max) {
      throw ConfigError("param", "range for '" + p.field + "' must have min <= max");
    }
    // Both bounds always bound (infinite when open): a text or object value then never matches,
    // since SQLite orders every TEXT after every number.
    w += " AND json_extract(inputs, ?) BETWEEN ? AND ?";
    binds.emplace_back(sqlite_path(parse_field("param", p.field)));
    binds.emplace_back(p.min);
    binds.emplace_back(p.max);
  }
  return w;
}

void bind_all(Statement& s, const std::vector<Bound>& binds) {
  int i = 1;
  for (const auto& b : binds) {
    std::visit([&](const auto& v) { s.bind(i, v); }, b);
    ++i;
  }
}

constexpr const char* kColumns = "key, engine_version, experiment, simulant, seed, fidelity, wall_s, created_at";

StoredRun read_row(const Statement& s, bool with_json) {
  StoredRun r;
  r.key = s.text(0);
  r.engine_version = s.text(1);
  r.experiment = s.text(2);
  r.simulant = s.optional_text(3);
  r.seed = s.optional_int64(4);
  r.fidelity = s.optional_text(5);
  r.wall_s = s.real(6);
  r.created_at_s = s.real(7);
  if (with_json) {
    r.inputs = json::parse(s.text(8));
    r.results = json::parse(s.text(9));
  }
  return r;
}

std::string csv_cell(const std::string& v) {
  if (v.find_first_of(",\"\r\n") == std::string::npos) return v;
  std::string q = "\"";
  for (char c : v) {
    if (c == '"') q += '"';
    q += c;
  }
  return q + "\"";
}

std::string csv_value(const json* v) {
  if (!v || v->is_null()) return "";
  if (v->is_string()) return v->get<std::string>();
  return v->dump();
}

// Dotted paths of all scalar leaves; arrays count as one leaf.
void collect_leaves(const json& node, const std::string& prefix, std::map<std::string, int>& out) {
  if (node.is_object()) {
    for (auto it = node.begin(); it != node.end(); ++it) {
      collect_leaves(it.value(), prefix.empty() ? it.key() : prefix + "." + it.key(), out);
    }
  } else if (!prefix.empty()) {
    out[prefix] = 1;
  }
}

// A flattened path as written by collect_leaves (member names may contain '-' but no '.').
const json* find_leaf(const json& root, const std::string& dotted) {
  const json* node = &root;
  size_t i = 0;
  while (i <= dotted.size()) {
    size_t dot = dotted.find('.', i);
    if (dot == std::string::npos) dot = dotted.size();
    if (!node->is_object()) return nullptr;
    auto it = node->find(dotted.substr(i, dot - i));
    if (it == node->end()) return nullptr;
    node = &*it;
    i = dot + 1;
  }
  return node;
}

}  // namespace

std::string run_key(const json& canonical) {
  const std::string text = canonical.dump();
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_Digest(text.data(), text.size(), md, &len, EVP_sha256(), nullptr) != 1) {
    throw std::runtime_error("OpenSSL EVP_Digest(SHA-256) failed");
  }
  static const char* hex = "0123456789abcdef";
  std::string out;
  out.reserve(2 * len);
  for (unsigned int i = 0; i < len; ++i) {
    out += hex[md[i] >> 4];
    out += hex[md[i] & 0xf];
  }
  return out;
}

json StoredRun::to_json(bool with_json) const {
  json j = {{"key", key},
            {"engine_version", engine_version},
            {"experiment", experiment},
            {"simulant", simulant ? json(*simulant) : json(nullptr)},
            {"seed", seed ? json(*seed) : json(nullptr)},
            {"fidelity", fidelity ? json(*fidelity) : json(nullptr)},
            {"wall_s", wall_s},
            {"created_at", iso8601_utc(created_at_s)},
            {"created_at_s", created_at_s}};
  if (with_json) {
    j["inputs"] = inputs;
    j["results"] = results;
  }
  return j;
}

ParamRange parse_param_range(const std::string& text) {
  auto eq = text.rfind('=');
  auto colon = eq == std::string::npos ? std::string::npos : text.find(':', eq);
  if (eq == std::string::npos || eq == 0 || colon == std::string::npos) {
    throw ConfigError("param", "'" + text + "' must be dotted.field=min:max (either bound may be empty)");
  }
  ParamRange r;
  r.field = text.substr(0, eq);
  parse_field("param", r.field);  // validate early
  auto num = [&](const std::string& s, double fallback) {
    if (s.empty()) return fallback;
    char* end = nullptr;
    double v = std::strtod(s.c_str(), &end);
    if (end != s.c_str() + s.size() || std::isnan(v)) {
      throw ConfigError("param", "'" + text + "': bound '" + s + "' is not a number");
    }
    return v;
  };
  r.min = num(text.substr(eq + 1, colon - eq - 1), -std::numeric_limits<double>::infinity());
  r.max = num(text.substr(colon + 1), std::numeric_limits<double>::infinity());
  if (r.min > r.max) throw ConfigError("param", "'" + text + "': min must be <= max");
  return r;
}

std::optional<StoredRun> RunStore::lookup(const std::string& key) const {
  Statement s(db_, std::string("SELECT ") + kColumns + ", inputs, results FROM runs WHERE key = ?");
  s.bind(1, key);
  if (!s.step()) return std::nullopt;
  return read_row(s, true);
}

std::vector<std::string> RunStore::keys_with_prefix(const std::string& prefix, std::size_t max) const {
  // A range on the primary key instead of LIKE, so the lookup is an index seek.
  Statement s(db_, "SELECT key FROM runs WHERE key >= ? AND key < ? ORDER BY key LIMIT ?");
  s.bind(1, prefix).bind(2, prefix + "\x7f").bind(3, static_cast<std::int64_t>(max));
  std::vector<std::string> out;
  while (s.step()) out.push_back(s.text(0));
  return out;
}

bool RunStore::insert(const json& canonical, const json& results, double wall_s) {
  if (!canonical.is_object()) throw ConfigError("", "canonical form must be a JSON object");
  auto required = [&](const char* name) {
    auto it = canonical.find(name);
    if (it == canonical.end() || !it->is_string()) throw ConfigError(name, "is required in the canonical form (a string)");
    return it->get<std::string>();
  };
  const std::string engine_version = required("engine_version");
  const std::string experiment = required("experiment");
  std::optional<std::string> simulant, fidelity;
  std::optional<std::int64_t> seed;
  if (auto it = canonical.find("simulant"); it != canonical.end() && it->is_string()) simulant = it->get<std::string>();
  if (auto it = canonical.find("fidelity"); it != canonical.end() && !it->is_null()) {
    fidelity = it->is_string() ? it->get<std::string>() : it->dump();
  }
  if (auto it = canonical.find("seed"); it != canonical.end() && it->is_number_integer()) seed = it->get<std::int64_t>();
  if (!std::isfinite(wall_s) || wall_s < 0) throw ConfigError("wall_s", "must be a finite number >= 0 s");
  const std::string key = run_key(canonical);
  const std::string inputs = canonical.dump();
  const std::string result_text = results.dump();
  return db_.transaction([&] {
    Statement s(db_,
                "INSERT INTO runs (key, engine_version, experiment, simulant, seed, fidelity, inputs, results, "
                "wall_s, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT (key) DO NOTHING");
    s.bind(1, key).bind(2, engine_version).bind(3, experiment).bind(4, simulant).bind(5, seed).bind(6, fidelity);
    s.bind(7, inputs).bind(8, result_text).bind(9, wall_s).bind(10, unix_now_s());
    s.run();
    return db_.changes() == 1;
  });
}

RunPage RunStore::query(const RunQuery& q) const {
  if (q.limit < 1 || q.limit > kMaxPage) {
    throw ConfigError("limit", "must be in [1, " + std::to_string(kMaxPage) + "], got " + std::to_string(q.limit));
  }
  std::vector<Bound> binds;
  std::string sql = std::string("SELECT ") + kColumns + (q.with_json ? ", inputs, results" : "") + " FROM runs" +
                    where_clause(q, binds);
  if (q.after) {
    auto [t, key] = parse_cursor(*q.after);
    sql += " AND (created_at < ? OR (created_at = ? AND key < ?))";
    binds.emplace_back(t);
    binds.emplace_back(t);
    binds.emplace_back(key);
  }
  // One row more than asked tells whether a next page exists.
  sql += " ORDER BY created_at DESC, key DESC LIMIT ? OFFSET ?";
  binds.emplace_back(static_cast<std::int64_t>(q.limit + 1));
  binds.emplace_back(static_cast<std::int64_t>(q.offset));
  Statement s(db_, sql);
  bind_all(s, binds);
  RunPage page;
  while (s.step()) {
    if (page.runs.size() == q.limit) {
      page.next = make_cursor(page.runs.back());
      break;
    }
    page.runs.push_back(read_row(s, q.with_json));
  }
  return page;
}

std::size_t RunStore::count(const RunQuery& q) const {
  std::vector<Bound> binds;
  Statement s(db_, "SELECT count(*) FROM runs" + where_clause(q, binds));
  bind_all(s, binds);
  s.step();
  return static_cast<std::size_t>(s.int64(0));
}

std::size_t export_csv(const RunStore& store, RunQuery q, const CsvColumns& columns, std::ostream& out,
                       std::optional<std::size_t> max_rows) {
  q.with_json = true;
  q.offset = 0;
  q.after.reset();
  std::vector<StoredRun> rows;
  for (;;) {
    q.limit = 1000;
    if (max_rows) q.limit = std::min<std::size_t>(q.limit, *max_rows - rows.size());
    if (q.limit == 0) break;
    RunPage page = store.query(q);
    for (auto& r : page.runs) rows.push_back(std::move(r));
    if (!page.next) break;
    q.after = page.next;
  }

  // Chosen fields are parsed as query paths (pairs in either order, [i] indices); discovered ones
  // are the flattened member paths of the stored documents.
  auto resolve = [&](const std::vector<std::string>& chosen, bool inputs) {
    std::vector<std::pair<std::string, std::vector<PathPart>>> cols;
    if (!chosen.empty()) {
      for (const auto& f : chosen) cols.emplace_back(f, parse_field(inputs ? "inputs" : "results", f));
      return std::make_pair(cols, false);
    }
    std::map<std::string, int> leaves;
    for (const auto& r : rows) collect_leaves(inputs ? r.inputs : r.results, "", leaves);
    for (const auto& [name, unused] : leaves) cols.emplace_back(name, std::vector<PathPart>{});
    return std::make_pair(cols, true);
  };
  auto [in_cols, in_flat] = resolve(columns.inputs, true);
  auto [res_cols, res_flat] = resolve(columns.results, false);

  out << "key,experiment,simulant,engine_version,seed,fidelity,created_at,wall_s";
  for (const auto& c : in_cols) out << "," << csv_cell("inputs." + c.first);
  for (const auto& c : res_cols) out << "," << csv_cell("results." + c.first);
  out << "\r\n";
  for (const auto& r : rows) {
    out << r.key << "," << csv_cell(r.experiment) << "," << csv_cell(r.simulant.value_or("")) << ","
        << csv_cell(r.engine_version) << "," << (r.seed ? std::to_string(*r.seed) : "") << ","
        << csv_cell(r.fidelity.value_or("")) << "," << iso8601_utc(r.created_at_s) << "," << format_double(r.wall_s);
    for (const auto& c : in_cols) {
      out << "," << csv_cell(csv_value(in_flat ? find_leaf(r.inputs, c.first) : find_path(r.inputs, c.second)));
    }
    for (const auto& c : res_cols) {
      out << "," << csv_cell(csv_value(res_flat ? find_leaf(r.results, c.first) : find_path(r.results, c.second)));
    }
    out << "\r\n";
  }
  return rows.size();
}

}  // namespace regocal
