#pragma once
// The run cache table: one row per distinct evaluation, keyed by the hash of its canonical form.
// The canonical form (regocal::canonical_form) holds the engine version, the experiment, every
// resolved config field, the fidelity and the seed, so equal keys mean the same simulation and a
// new engine version can never be served an old row.
#include <cstdint>
#include <iosfwd>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "db/database.hpp"
#include "engine/config/config_reader.hpp"

namespace regocal {

// Lower-case hex SHA-256 of canonical.dump(): compact JSON with object keys sorted (nlohmann's
// default object is an ordered std::map), so the key does not depend on how a config was written.
std::string run_key(const json& canonical);

struct StoredRun {
  std::string key;
  std::string engine_version;
  std::string experiment;
  std::optional<std::string> simulant;
  std::optional<std::int64_t> seed;
  std::optional<std::string> fidelity;  // the canonical "fidelity" field (a string, or a number as text)
  json inputs;                          // the canonical form
  json results;                         // the evaluation's result.json
  double wall_s = 0.0;
  double created_at_s = 0.0;            // Unix seconds (UTC)
  // {"key", "engine_version", "experiment", "simulant", "seed", "fidelity", "wall_s",
  //  "created_at" (ISO 8601), "created_at_s", and "inputs"/"results" when `with_json`}.
  json to_json(bool with_json = true) const;
};

// `field` is a dotted path into the inputs ("pairs.regolith-regolith.sliding_friction"); `[i]`
// indexes arrays ("particles.radii_m[0]"). A pair name under "pairs" is matched in either order.
// Bounds are inclusive; an infinite bound is no bound.
struct ParamRange {
  std::string field;
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
};
// Parses "dotted.key=min:max" (either side may be empty: "x=0.2:" is x >= 0.2).
ParamRange parse_param_range(const std::string& text);

struct RunQuery {
  std::optional<std::string> experiment;
  std::optional<std::string> simulant;
  std::optional<std::string> engine_version;
  std::optional<double> created_from_s;   // created_at >= from
  std::optional<double> created_until_s;  // created_at <  until
  std::vector<ParamRange> params;         // all must hold
  std::size_t limit = 100;                // page size, 1..10000
  std::size_t offset = 0;                 // rows to skip (prefer `after` for deep pages)
  std::optional<std::string> after;       // keyset cursor: RunPage::next of the previous page
  bool with_json = true;                  // false: leave inputs/results empty (cheaper listings)
};

// Runs newest first (created_at, then key, descending). `next` is set when more rows may follow.
struct RunPage {
  std::vector<StoredRun> runs;
  std::optional<std::string> next;
};

class RunStore {
 public:
  explicit RunStore(Database& db) : db_(db) {}

  std::optional<StoredRun> lookup(const std::string& key) const;
  // Keys starting with `prefix` (at most `max` of them), for abbreviated keys on the CLI.
  std::vector<std::string> keys_with_prefix(const std::string& prefix, std::size_t max = 2) const;

  // Stores one run in a single transaction (a crash leaves either the whole row or none).
  // experiment and engine_version are read from the canonical form (ConfigError if missing);
  // simulant, seed and fidelity when present. Returns false and changes nothing if the key exists.
  bool insert(const json& canonical, const json& results, double wall_s);

  RunPage query(const RunQuery& q) const;
  std::size_t count(const RunQuery& q) const;  // rows matching the filters (ignores paging)

 private:
  Database& db_;
};

// Which columns a CSV export has after the fixed ones (key, experiment, simulant, engine_version,
// seed, fidelity, created_at, wall_s): dotted fields of the inputs and of the results. When a list
// is empty, every scalar leaf found in the exported rows is used (arrays become one JSON cell).
struct CsvColumns {
  std::vector<std::string> inputs;
  std::vector<std::string> results;
};
// Writes every run matching the filters of `q` (its paging fields are ignored; `max_rows` caps the
// count), newest first, as RFC 4180 CSV with a header line. Returns the number of rows written.
std::size_t export_csv(const RunStore& store, RunQuery q, const CsvColumns& columns, std::ostream& out,
                       std::optional<std::size_t> max_rows = std::nullopt);

}  // namespace regocal
