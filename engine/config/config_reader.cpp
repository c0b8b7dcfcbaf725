#include "engine/config/config_reader.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>

#include "engine/core/format_number.hpp"

namespace regocal {

namespace {
std::string type_name(const json& v) {
  if (v.is_number()) return "number";
  if (v.is_string()) return "string";
  if (v.is_boolean()) return "boolean";
  if (v.is_array()) return "array";
  if (v.is_object()) return "object";
  return "null";
}
}  // namespace

bool Range::contains(double v) const {
  if (!std::isfinite(v)) return false;
  if (min_open ? !(v > min) : !(v >= min)) return false;
  if (max_open ? !(v < max) : !(v <= max)) return false;
  return true;
}

std::string Range::describe() const {
  std::string lo = std::isinf(min) ? "-inf" : format_number(min);
  std::string hi = std::isinf(max) ? "inf" : format_number(max);
  return std::string(min_open ? "(" : "[") + lo + ", " + hi + (max_open ? ")" : "]");
}

Range closed(double lo, double hi) { return Range{lo, hi, false, false}; }
Range positive(double hi) { return Range{0.0, hi, true, false}; }
Range at_least(double lo) { return Range{lo, std::numeric_limits<double>::infinity(), false, false}; }

FieldReader::FieldReader(const json& object, std::string path, json* resolved)
    : object_(&object), path_(std::move(path)), resolved_(resolved) {
  if (!object.is_object()) {
    throw ConfigError(path_, "must be a JSON object, got " + type_name(object));
  }
  if (resolved_ && !resolved_->is_object()) *resolved_ = json::object();
}

const json& FieldReader::empty_object() {
  static const json e = json::object();
  return e;
}

std::string FieldReader::path_of(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

void FieldReader::fail(const std::string& key, const std::string& message) const {
  throw ConfigError(path_of(key), message);
}

const json* FieldReader::find(const std::string& key) const {
  auto it = object_->find(key);
  if (it == object_->end()) return nullptr;
  read_.push_back(key);
  return &*it;
}

void FieldReader::record(const std::string& key, const json& value) const {
  if (resolved_) (*resolved_)[key] = value;
}

bool FieldReader::has(const std::string& key) const { return object_->contains(key); }

double FieldReader::number(const std::string& key, const Range& range) const {
  const json* v = find(key);
  if (!v) fail(key, "is required (a number in " + range.describe() + ")");
  if (!v->is_number()) fail(key, "must be a number in " + range.describe() + ", got " + type_name(*v));
  double d = v->get<double>();
  if (!range.contains(d)) {
    fail(key, "value " + format_number(d) + " is out of range; allowed " + range.describe());
  }
  record(key, d);
  return d;
}

double FieldReader::number(const std::string& key, const Range& range, double fallback) const {
  if (!has(key)) {
    record(key, fallback);
    return fallback;
  }
  return number(key, range);
}

long FieldReader::integer(const std::string& key, long lo, long hi) const {
  const json* v = find(key);
  std::string allowed = "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (!v) fail(key, "is required (" + allowed + ")");
  if (!v->is_number()) fail(key, "must be " + allowed + ", got " + type_name(*v));
  double d = v->get<double>();
  if (d != std::floor(d) || d < static_cast<double>(lo) || d > static_cast<double>(hi)) {
    fail(key, "value " + format_number(d) + " is not allowed; must be " + allowed);
  }
  long n = static_cast<long>(d);
  record(key, n);
  return n;
}

long FieldReader::integer(const std::string& key, long lo, long hi, long fallback) const {
  if (!has(key)) {
    record(key, fallback);
    return fallback;
  }
  return integer(key, lo, hi);
}

bool FieldReader::boolean(const std::string& key, bool fallback) const {
  const json* v = find(key);
  if (!v) {
    record(key, fallback);
    return fallback;
  }
  if (!v->is_boolean()) fail(key, "must be true or false, got " + type_name(*v));
  record(key, v->get<bool>());
  return v->get<bool>();
}

std::string FieldReader::text(const std::string& key) const {
  const json* v = find(key);
  if (!v) fail(key, "is required (a string)");
  if (!v->is_string()) fail(key, "must be a string, got " + type_name(*v));
  record(key, *v);
  return v->get<std::string>();
}

std::string FieldReader::text(const std::string& key, const std::vector<std::string>& allowed) const {
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + ("'" + a + "'");
  const json* v = find(key);
  if (!v) fail(key, "is required (one of " + list + ")");
  if (!v->is_string()) fail(key, "must be one of " + list + ", got " + type_name(*v));
  std::string s = v->get<std::string>();
  if (std::find(allowed.begin(), allowed.end(), s) == allowed.end()) {
    fail(key, "value '" + s + "' is not allowed; must be one of " + list);
  }
  record(key, s);
  return s;
}

std::string FieldReader::text(const std::string& key, const std::vector<std::string>& allowed,
                              const std::string& fallback) const {
  if (!has(key)) {
    record(key, fallback);
    return fallback;
  }
  return text(key, allowed);
}

std::vector<double> FieldReader::numbers(const std::string& key, const Range& range, size_t min_count,
                                         size_t max_count) const {
  const json* v = find(key);
  std::string what = "an array of " + std::to_string(min_count) + " to " + std::to_string(max_count) +
                     " numbers in " + range.describe();
  if (!v) fail(key, "is required (" + what + ")");
  if (!v->is_array()) fail(key, "must be " + what + ", got " + type_name(*v));
  if (v->size() < min_count || v->size() > max_count) {
    fail(key, "has " + std::to_string(v->size()) + " entries; must be " + what);
  }
  std::vector<double> out;
  for (size_t i = 0; i < v->size(); ++i) {
    const json& e = (*v)[i];
    std::string at = key + "[" + std::to_string(i) + "]";
    if (!e.is_number()) fail(at, "must be a number in " + range.describe() + ", got " + type_name(e));
    double d = e.get<double>();
    if (!range.contains(d)) fail(at, "value " + format_number(d) + " is out of range; allowed " + range.describe());
    out.push_back(d);
  }
  record(key, out);
  return out;
}

Vec3 FieldReader::vec3(const std::string& key, const Range& range) const {
  auto v = numbers(key, range, 3, 3);
  return {v[0], v[1], v[2]};
}

Vec3 FieldReader::vec3(const std::string& key, const Range& range, const Vec3& fallback) const {
  if (!has(key)) {
    record(key, json::array({fallback.x, fallback.y, fallback.z}));
    return fallback;
  }
  return vec3(key, range);
}

std::vector<FieldReader> FieldReader::objects(const std::string& key, const std::string& what, size_t min_count) const {
  const json& arr = raw(key);
  const std::string expected = std::string(min_count > 0 ? "a non-empty array" : "an array") + " of " + what;
  if (!arr.is_array()) fail(key, "must be " + expected + ", got " + type_name(arr));
  if (arr.size() < min_count) fail(key, "must be " + expected);
  std::vector<FieldReader> out;
  out.reserve(arr.size());
  for (size_t i = 0; i < arr.size(); ++i) out.emplace_back(arr[i], path_of(key) + "[" + std::to_string(i) + "]", nullptr);
  return out;
}

FieldReader FieldReader::object(const std::string& key) const {
  const json* v = find(key);
  if (!v) fail(key, "is required (an object)");
  if (!v->is_object()) fail(key, "must be an object, got " + type_name(*v));
  json* child = nullptr;
  if (resolved_) {
    (*resolved_)[key] = json::object();
    child = &(*resolved_)[key];
  }
  return FieldReader(*v, path_of(key), child);
}

FieldReader FieldReader::object_as(const std::string& key, const std::string& resolved_key) const {
  const json* v = find(key);
  if (!v) fail(key, "is required (an object)");
  if (!v->is_object()) fail(key, "must be an object, got " + type_name(*v));
  json* child = nullptr;
  if (resolved_) {
    (*resolved_)[resolved_key] = json::object();
    child = &(*resolved_)[resolved_key];
  }
  return FieldReader(*v, path_of(key), child);
}

FieldReader FieldReader::object_or_empty(const std::string& key) const {
  if (!has(key)) {
    json* child = nullptr;
    if (resolved_) {
      (*resolved_)[key] = json::object();
      child = &(*resolved_)[key];
    }
    return FieldReader(empty_object(), path_of(key), child);
  }
  return object(key);
}

const json& FieldReader::raw(const std::string& key) const {
  const json* v = find(key);
  if (!v) fail(key, "is required");
  record(key, *v);
  return *v;
}

std::vector<std::string> FieldReader::keys() const {
  std::vector<std::string> k;
  for (auto it = object_->begin(); it != object_->end(); ++it) k.push_back(it.key());
  return k;
}

void FieldReader::finish() const {
  for (auto it = object_->begin(); it != object_->end(); ++it) {
    // Keys starting with '_' are comments (e.g. "_about": where a value comes from). They are never
    // read, so they are not part of the resolved config or of a cache key.
    if (!it.key().empty() && it.key()[0] == '_') continue;
    if (std::find(read_.begin(), read_.end(), it.key()) == read_.end()) {
      throw ConfigError(path_of(it.key()), "is not a known field here");
    }
  }
}

json load_json_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError("", "cannot open config file '" + path + "'");
  try {
    return json::parse(in);
  } catch (const json::parse_error& e) {
    throw ConfigError("", "config file '" + path + "' is not valid JSON: " + e.what());
  }
}

std::string canonical_pair_name(const std::string& a, const std::string& b) {
  return a <= b ? a + "-" + b : b + "-" + a;
}

std::pair<std::string, std::string> split_pair_name(const std::string& field, const std::string& pair) {
  auto dash = pair.find('-');
  if (dash == std::string::npos || dash == 0 || dash + 1 >= pair.size() ||
      pair.find('-', dash + 1) != std::string::npos) {
    throw ConfigError(field, "pair name '" + pair + "' must be two material names joined by '-'");
  }
  return {pair.substr(0, dash), pair.substr(dash + 1)};
}

std::vector<std::string> split_dotted_key(const std::string& dotted_key) {
  std::vector<std::string> parts;
  std::string cur;
  for (char c : dotted_key) {
    if (c == '.') {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  parts.push_back(cur);
  return parts;
}

void apply_override(json& config, const std::string& dotted_key, const json& value) {
  if (dotted_key.empty()) throw ConfigError("--set", "empty key");
  const std::vector<std::string> parts = split_dotted_key(dotted_key);
  json* node = &config;
  for (size_t i = 0; i < parts.size(); ++i) {
    std::string part = parts[i];
    if (part.empty()) throw ConfigError(dotted_key, "key has an empty component");
    if (!node->is_object()) throw ConfigError(dotted_key, "'" + part + "' is below a field that is not an object");
    // A pair written in the other order addresses the same entry.
    if (i == 1 && parts[0] == "pairs" && !node->contains(part) && part.find('-') != std::string::npos) {
      auto [a, b] = split_pair_name(dotted_key, part);
      std::string swapped = b + "-" + a;
      if (node->contains(swapped)) part = swapped;
    }
    if (i + 1 == parts.size()) {
      (*node)[part] = value;
    } else {
      if (!node->contains(part)) (*node)[part] = json::object();
      node = &(*node)[part];
    }
  }
}

void apply_override(json& config, const std::string& assignment) {
  auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw ConfigError("--set", "'" + assignment + "' must have the form dotted.key=value");
  }
  std::string key = assignment.substr(0, eq);
  std::string text = assignment.substr(eq + 1);
  json value;
  try {
    value = json::parse(text);
  } catch (const json::parse_error&) {
    value = text;
  }
  apply_override(config, key, value);
}

}  // namespace regocal
