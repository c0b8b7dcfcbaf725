#include "engine/evaluator/replicates.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

namespace regocal {

namespace {

constexpr std::int64_t kMaxSeed = 2147483647;  // the range of an experiment's `seed`
constexpr std::size_t kMaxReplicates = 64;     // a replicate set is a handful of runs, not a sweep

const json& replicates_field(const json& config) {
  if (!config.is_object()) throw ConfigError("", "config must be a JSON object");
  const json& r = config.at("replicates");
  if (!r.is_object()) throw ConfigError("replicates", "must be an object: {\"seeds\": [..]} or {\"count\": S}");
  return r;
}

std::int64_t base_seed(const json& config) {
  auto it = config.find("seed");
  if (it == config.end()) return 1;  // the experiments' default seed
  if (!it->is_number_integer() || it->get<std::int64_t>() < 0 || it->get<std::int64_t>() > kMaxSeed)
    throw ConfigError("seed", "must be an integer in [0, 2147483647]");
  return it->get<std::int64_t>();
}

// Numeric leaves of `j` by dotted path (objects recursed, arrays and non-numbers skipped).
void numeric_leaves(const json& j, const std::string& prefix, std::map<std::string, double>& out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string path = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_object()) {
      numeric_leaves(*it, path, out);
    } else if (it->is_number()) {
      out[path] = it->get<double>();
    }
  }
}

// Booleans true for every seed stay true; strings every seed agrees on are kept; objects merge.
json common_non_numeric(const std::vector<const json*>& results) {
  json out = json::object();
  const json& first = *results.front();
  for (auto it = first.begin(); it != first.end(); ++it) {
    std::vector<const json*> same;
    for (const json* r : results) {
      auto f = r->find(it.key());
      if (f == r->end() || f->type() != it->type()) break;
      same.push_back(&*f);
    }
    if (same.size() != results.size()) continue;
    if (it->is_object()) {
      json sub = common_non_numeric(same);
      if (!sub.empty()) out[it.key()] = sub;
    } else if (it->is_boolean()) {
      bool all = true;
      for (const json* v : same) all = all && v->get<bool>();
      out[it.key()] = all;
    } else if (it->is_string()) {
      bool agree = true;
      for (const json* v : same) agree = agree && *v == *it;
      if (agree) out[it.key()] = *it;
    }
  }
  return out;
}

void set_dotted(json& j, const std::string& path, double value) {
  json* node = &j;
  std::size_t start = 0;
  for (;;) {
    const std::size_t dot = path.find('.', start);
    const std::string part = path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (dot == std::string::npos) {
      (*node)[part] = value;
      return;
    }
    node = &(*node)[part];
    start = dot + 1;
  }
}

// Folds the progress of concurrently running singles into one monotone fraction. A worker thread
// runs one single at a time and reports its progress from that thread, so a fraction that falls
// on a thread means its previous run finished.
class ProgressFold {
 public:
  ProgressFold(std::function<void(const Progress&)> sink, std::size_t runs) : sink_(std::move(sink)), runs_(runs) {}
  void operator()(const Progress& p) {
    std::lock_guard<std::mutex> g(mutex_);
    double& current = running_[std::this_thread::get_id()];
    if (p.fraction + 1e-9 < current) ++finished_;
    current = p.fraction;
    double sum = static_cast<double>(finished_);
    for (const auto& [id, f] : running_) sum += f;
    best_ = std::max(best_, std::min(1.0, sum / static_cast<double>(runs_)));
    Progress out = p;
    out.fraction = best_;
    out.message = std::to_string(runs_) + " runs (replicates): " + p.message;
    sink_(out);
  }

 private:
  std::function<void(const Progress&)> sink_;
  std::size_t runs_;
  std::mutex mutex_;
  std::map<std::thread::id, double> running_;
  std::size_t finished_ = 0;
  double best_ = 0;
};

}  // namespace

bool has_replicates(const json& config) { return config.is_object() && config.contains("replicates"); }

std::vector<std::int64_t> replicate_seeds(const json& config) {
  const json& r = replicates_field(config);
  for (auto it = r.begin(); it != r.end(); ++it)
    if (it.key() != "seeds" && it.key() != "count" && it.key().rfind('_', 0) != 0)
      throw ConfigError("replicates." + it.key(), "is not a field of replicates (fields: seeds, count)");
  const bool has_seeds = r.contains("seeds"), has_count = r.contains("count");
  if (has_seeds == has_count) throw ConfigError("replicates", "give exactly one of seeds (a list) or count (a number of seeds)");
  std::vector<std::int64_t> seeds;
  if (has_count) {
    const json& c = r["count"];
    if (!c.is_number_integer() || c.get<std::int64_t>() < 1 || c.get<std::int64_t>() > static_cast<std::int64_t>(kMaxReplicates))
      throw ConfigError("replicates.count", "must be an integer in [1, 64]");
    const std::int64_t first = base_seed(config), count = c.get<std::int64_t>();
    if (first + count - 1 > kMaxSeed) throw ConfigError("replicates.count", "seed + count - 1 must not exceed 2147483647");
    for (std::int64_t s = 0; s < count; ++s) seeds.push_back(first + s);
  } else {
    const json& list = r["seeds"];
    if (!list.is_array() || list.empty() || list.size() > kMaxReplicates)
      throw ConfigError("replicates.seeds", "must be a list of 1 to 64 seeds");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const json& s = list[i];
      if (!s.is_number_integer() || s.get<std::int64_t>() < 0 || s.get<std::int64_t>() > kMaxSeed)
        throw ConfigError("replicates.seeds[" + std::to_string(i) + "]", "must be an integer in [0, 2147483647]");
      seeds.push_back(s.get<std::int64_t>());
    }
    std::sort(seeds.begin(), seeds.end());
    if (std::adjacent_find(seeds.begin(), seeds.end()) != seeds.end())
      throw ConfigError("replicates.seeds", "lists a seed twice (replicates need distinct seeds)");
  }
  return seeds;
}

std::vector<json> expand_replicates(const json& config) {
  const std::vector<std::int64_t> seeds = replicate_seeds(config);
  std::vector<json> out;
  for (std::int64_t s : seeds) {
    json single = config;
    single.erase("replicates");
    single["seed"] = s;
    out.push_back(std::move(single));
  }
  return out;
}

json canonical_replicate_form(const json& config, const std::function<json(const json&)>& single_canonical) {
  const std::vector<std::int64_t> seeds = replicate_seeds(config);
  json base = config;
  base.erase("replicates");
  base["seed"] = seeds.front();  // any seed of the set: its canonical form is what is checked
  json canon = single_canonical(base);
  canon.erase("seed");
  canon["replicates"] = {{"seeds", seeds}};
  return canon;
}

json aggregate_replicates(const std::vector<std::int64_t>& seeds, const std::vector<Evaluation>& runs) {
  if (runs.empty() || runs.size() != seeds.size()) throw std::invalid_argument("aggregate_replicates: one run per seed");
  std::vector<std::map<std::string, double>> leaves(runs.size());
  for (std::size_t i = 0; i < runs.size(); ++i) numeric_leaves(runs[i].result, "", leaves[i]);
  std::vector<const json*> results;
  for (const auto& r : runs) results.push_back(&r.result);

  json out = common_non_numeric(results);
  json sd = json::object(), per_seed = json::object();
  const double n = static_cast<double>(runs.size());
  for (const auto& [path, first] : leaves.front()) {
    std::vector<double> v;
    for (const auto& l : leaves) {
      auto f = l.find(path);
      if (f == l.end()) break;
      v.push_back(f->second);
    }
    if (v.size() != runs.size()) continue;  // a field some seed does not have is not aggregated
    double mean = 0;
    for (double x : v) mean += x / n;
    double ss = 0;
    for (double x : v) ss += (x - mean) * (x - mean);
    set_dotted(out, path, mean);
    set_dotted(sd, path, runs.size() > 1 ? std::sqrt(ss / (n - 1)) : 0.0);
    per_seed[path] = v;
  }
  int valid = 0;
  json keys = json::array();
  for (const auto& r : runs) {
    valid += r.result.value("valid", true) ? 1 : 0;
    keys.push_back(r.key);
  }
  out["seed_sd"] = sd;
  out["replicates"] = {{"seeds", seeds}, {"count", runs.size()}, {"valid_count", valid}, {"keys", keys}, {"per_seed", per_seed}};
  return out;
}

std::vector<Evaluation> evaluate_with_replicates(const std::vector<json>& configs, const RunContext& context,
                                                 const BatchFunction& evaluate_singles) {
  std::vector<json> singles;
  std::vector<std::size_t> first(configs.size()), count(configs.size());
  std::vector<std::vector<std::int64_t>> seeds(configs.size());
  for (std::size_t i = 0; i < configs.size(); ++i) {
    first[i] = singles.size();
    if (has_replicates(configs[i])) {
      seeds[i] = replicate_seeds(configs[i]);
      for (auto& s : expand_replicates(configs[i])) singles.push_back(std::move(s));
    } else {
      singles.push_back(configs[i]);
    }
    count[i] = singles.size() - first[i];
  }
  RunContext ctx = context;
  if (context.progress && singles.size() > configs.size()) {
    auto fold = std::make_shared<ProgressFold>(context.progress, singles.size());
    ctx.progress = [fold](const Progress& p) { (*fold)(p); };
  }
  const std::vector<Evaluation> runs = evaluate_singles(singles, ctx);
  std::vector<Evaluation> out;
  for (std::size_t i = 0; i < configs.size(); ++i) {
    if (!has_replicates(configs[i])) {
      out.push_back(runs[first[i]]);
      continue;
    }
    std::vector<Evaluation> mine(runs.begin() + static_cast<long>(first[i]), runs.begin() + static_cast<long>(first[i] + count[i]));
    Evaluation e;
    e.result = aggregate_replicates(seeds[i], mine);
    e.cached = std::all_of(mine.begin(), mine.end(), [](const Evaluation& m) { return m.cached; });
    out.push_back(std::move(e));
  }
  return out;
}

}  // namespace regocal
