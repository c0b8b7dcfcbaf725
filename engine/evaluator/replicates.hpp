#pragma once
// Replicates with common random numbers. A DEM run is one realisation: the seed places the grains,
// and a heap of a few thousand grains scatters by 1-3 deg between seeds (docs/repose.md, noise/cost
// table). An experiment config may therefore ask for S seeds:
//
//   "replicates": {"seeds": [1, 2, 3, 4]}     or     "replicates": {"count": 4}
//
// ("count" means the seeds seed, seed + 1, ..., seed + count - 1 of the config's own `seed`, default 1).
// The same seeds are used at every parameter point a caller sends, so a difference between two
// points is not seed noise ("common random numbers"). Each seed is evaluated as an ordinary
// single-seed config (the `replicates` field removed and `seed` set) through the evaluator in hand,
// so the run cache stores and serves every single-seed run on its own; the replicate result is the
// aggregate of those runs and is recomputed, not stored. Its canonical form (and so its key) is the
// base config's with `seed` replaced by the sorted seed list, so it covers the seed set.
//
// Aggregate (a replicate result):
//  * every numeric field found in every seed's result (objects recursed, arrays left out) holds the
//    mean over seeds at its usual path, so a job that targets `angles_deg.h_over_r` reads the mean;
//  * `seed_sd` mirrors those fields with the sample standard deviation over seeds (0 for one seed);
//  * a boolean is true only if it is true for every seed (`valid`: every heap valid), a string is
//    kept when every seed agrees;
//  * `replicates`: {seeds, count, valid_count, keys (cache keys when the evaluator has them),
//    per_seed: {dotted path: [value of each seed]}}.
// Replicates run concurrently when there are more threads than one run uses (evaluate_batch).
#include <cstdint>
#include <functional>
#include <vector>

#include "engine/evaluator/evaluator.hpp"

namespace regocal {

// True when `config` asks for replicates (has a "replicates" field).
bool has_replicates(const json& config);

// The seeds a replicate config asks for, sorted and distinct. Throws ConfigError naming
// `replicates.seeds` / `replicates.count` (1..64 seeds, each in [0, 2147483647]).
std::vector<std::int64_t> replicate_seeds(const json& config);

// One single-seed config per seed, in the order of replicate_seeds().
std::vector<json> expand_replicates(const json& config);

// Canonical form of a replicate config: `single_canonical` of the base config (replicates removed),
// without its `seed`, plus "replicates": {"seeds": [...]}.
json canonical_replicate_form(const json& config, const std::function<json(const json&)>& single_canonical);

// Mean / seed_sd / replicates record of the seeds' results (see the header comment).
json aggregate_replicates(const std::vector<std::int64_t>& seeds, const std::vector<Evaluation>& runs);

// Evaluates a batch in which some configs ask for replicates: every config is expanded to its
// single-seed configs, all of them go to `evaluate_singles` in one call (so q points x S seeds
// share the workers), and each replicate config gets the aggregate of its seeds. A config without
// replicates passes through. Progress of the singles is folded into one monotone fraction.
using BatchFunction = std::function<std::vector<Evaluation>(const std::vector<json>&, const RunContext&)>;
std::vector<Evaluation> evaluate_with_replicates(const std::vector<json>& configs, const RunContext& context,
                                                 const BatchFunction& evaluate_singles);

}  // namespace regocal
