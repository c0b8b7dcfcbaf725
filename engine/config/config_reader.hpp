#pragma once
// Validated access to JSON configs. Every field is read through a FieldReader, which
//  - names the field by its full dotted path in every error ("materials.regolith.youngs_modulus_Pa"),
//  - checks type and allowed range, and says the range in the message,
//  - records the value it hands out (defaults included) into a `resolved` JSON tree, so the
//    canonical form of a config is exactly what the engine used (this is what the run cache keys on),
//  - rejects fields nobody read (finish()), so a typo never silently falls back to a default; keys
//    starting with '_' are comments and are skipped (never read, never part of a cache key).
#include <nlohmann/json.hpp>

#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/core/errors.hpp"
#include "engine/core/vec3.hpp"

namespace regocal {

using json = nlohmann::json;

// Closed or open interval for a numeric field; `unit` only decorates the error message.
struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;
  bool max_open = false;
  bool contains(double v) const;
  std::string describe() const;
};
Range closed(double lo, double hi);
Range positive(double hi = std::numeric_limits<double>::infinity());  // (0, hi]
Range at_least(double lo);

class FieldReader {
 public:
  // `resolved` may be null when the caller does not need the canonical form.
  FieldReader(const json& object, std::string path, json* resolved);

  double number(const std::string& key, const Range& range) const;
  double number(const std::string& key, const Range& range, double fallback) const;
  long integer(const std::string& key, long lo, long hi) const;
  long integer(const std::string& key, long lo, long hi, long fallback) const;
  bool boolean(const std::string& key, bool fallback) const;
  std::string text(const std::string& key) const;
  std::string text(const std::string& key, const std::vector<std::string>& allowed) const;
  std::string text(const std::string& key, const std::vector<std::string>& allowed,
                   const std::string& fallback) const;
  std::vector<double> numbers(const std::string& key, const Range& range, size_t min_count,
                              size_t max_count) const;
  Vec3 vec3(const std::string& key, const Range& range) const;
  Vec3 vec3(const std::string& key, const Range& range, const Vec3& fallback) const;

  bool has(const std::string& key) const;
  FieldReader object(const std::string& key) const;           // required nested object
  FieldReader object_or_empty(const std::string& key) const;  // missing -> empty object
  // Nested object recorded in the resolved tree under another name (canonical pair names).
  FieldReader object_as(const std::string& key, const std::string& resolved_key) const;
  // Raw JSON of a field (marked as read, copied verbatim into the resolved tree).
  const json& raw(const std::string& key) const;
  // A required array of at least `min_count` objects, one reader per element (path `key[i]`);
  // `what` says what the entries are, for the error ("{name, fit, predict}"). Copied verbatim
  // into the resolved tree, like raw().
  std::vector<FieldReader> objects(const std::string& key, const std::string& what, size_t min_count = 0) const;
  std::vector<std::string> keys() const;

  // Throws ConfigError naming the first field that was present but never read.
  void finish() const;

  std::string path_of(const std::string& key) const;
  const std::string& path() const { return path_; }
  [[noreturn]] void fail(const std::string& key, const std::string& message) const;

 private:
  const json* find(const std::string& key) const;
  void record(const std::string& key, const json& value) const;

  const json* object_;
  std::string path_;
  json* resolved_;
  mutable std::vector<std::string> read_;
  static const json& empty_object();
};

// Reads a JSON file; errors name the file and the parse position.
json load_json_file(const std::string& path);

// Applies `dotted.key=value` to a config: the value is parsed as JSON when it can be (numbers,
// booleans, arrays), otherwise taken as a string. A pair key `pairs.a-b.x` finds `pairs.b-a` too.
void apply_override(json& config, const std::string& assignment);
void apply_override(json& config, const std::string& dotted_key, const json& value);

// "a.b.c" -> {"a", "b", "c"} (empty components kept, so callers can reject them).
std::vector<std::string> split_dotted_key(const std::string& dotted_key);

// "steel" + "regolith" -> "regolith-steel": a pair is the same whichever order it is written in.
std::string canonical_pair_name(const std::string& a, const std::string& b);
// Splits "a-b" into its two material names; throws ConfigError for anything else.
std::pair<std::string, std::string> split_pair_name(const std::string& field, const std::string& pair);

}  // namespace regocal
