// Engine twins: data sets made by the DEM with a hidden effect, diagnosed with the base model
// (engine_twin.hpp has the method, step by step).
#include "optimizer/diagnosis/engine_twin.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "optimizer/random.hpp"

namespace regocal {

namespace {

// Realisation r's data seeds start this far apart (a twin has far fewer data seeds).
constexpr long kRealisationSeedStride = 1000;
// An engine effect's size search (search_effect_amplitude): at most this many steps after the top
// of the prior, done within this relative distance of the requested magnitude.
constexpr int kAmplitudeSteps = 6;
constexpr double kAmplitudeTolerance = 0.15;

}  // namespace

EngineTwinDesign parse_engine_twin_design(const json& design, const std::string& base_dir) {
  if (!design.is_object() || !design.contains("twin")) throw ConfigError("twin", "an engine-twin design needs a 'twin' block");
  EngineTwinDesign d;
  d.base_dir = base_dir;
  d.spec = design;
  d.spec.erase("twin");
  if (!d.spec.contains("job") || !d.spec["job"].is_object()) throw ConfigError("job", "an engine-twin design needs an inline 'job'");
  FieldReader t(design.at("twin"), "twin", nullptr);
  FieldReader truth = t.object("truth");
  for (const auto& k : truth.keys()) d.truth[k] = truth.number(k, Range{});  // bounds: the spec's parser below
  truth.finish();
  d.data_seeds = static_cast<int>(t.integer("data_seeds", 2, 64, 5));
  d.data_first_seed = t.integer("data_first_seed", 0, 1000000000L, 1001);
  const json& hidden = t.raw("hidden");
  if (!hidden.is_array() || hidden.empty()) t.fail("hidden", "must be a non-empty array of effect names");
  for (size_t i = 0; i < hidden.size(); ++i) {
    if (!hidden[i].is_string()) t.fail("hidden[" + std::to_string(i) + "]", "must be an effect name");
    d.hidden.push_back(hidden[i].get<std::string>());
  }
  d.missing = t.has("missing") ? t.text("missing") : "";
  d.magnitudes = t.numbers("magnitudes_sigma", positive(50.0), 1, 10);
  t.finish();
  // The spec itself must parse, with the truth as its incumbent (names and bounds checked there).
  json j = d.spec;
  j["incumbent"] = d.truth;
  j["polish_incumbent"] = true;
  const DiagnosisSpec spec = parse_diagnosis_spec(j, base_dir);
  if (static_cast<long>(spec.first_seed) + spec.seeds > d.data_first_seed) {
    throw ConfigError("twin.data_first_seed", "must lie above the diagnosis's own seeds (first_seed + seeds = " +
                                                  std::to_string(spec.first_seed + spec.seeds) + ")");
  }
  auto in_library = [&](const std::string& name) { return find_effect(spec.effects, name) != nullptr; };
  for (size_t i = 0; i < d.hidden.size(); ++i) {
    if (!in_library(d.hidden[i])) throw ConfigError("twin.hidden[" + std::to_string(i) + "]", "'" + d.hidden[i] + "' is not an effect of the spec");
  }
  if (!d.missing.empty() && !in_library(d.missing)) throw ConfigError("twin.missing", "'" + d.missing + "' is not an effect of the spec");
  return d;
}

EngineTwinDesign load_engine_twin_design(const std::string& path) {
  return parse_engine_twin_design(load_json_file(path), std::filesystem::path(path).parent_path().string());
}

EngineTwinGenerator::EngineTwinGenerator(const EngineTwinDesign& design, Evaluator& evaluator, int replicates, int threads,
                                         std::function<void(const std::string&)> progress)
    : design_(design), evaluator_(evaluator), threads_(threads), progress_(std::move(progress)) {
  json j = design.spec;
  j["incumbent"] = design.truth;
  j["polish_incumbent"] = true;
  spec_ = parse_diagnosis_spec(j, design.base_dir);
  for (const auto& p : spec_.job.parameters) theta_.push_back(design.truth.at(p.name));
  for (const auto& t : spec_.job.targets) sigma_lab_.push_back(t.sigma);
  // Step 2: the null data of every realisation, and the data seeds' pooled scatter.
  std::vector<double> var(sigma_lab_.size(), 0.0);
  for (int r = 0; r < replicates; ++r) {
    if (progress_) progress_("null data, realisation " + std::to_string(r + 1) + " of " + std::to_string(replicates));
    null_.push_back(predict(r, "", 0.0));
    for (size_t i = 0; i < var.size(); ++i) var[i] += null_.back().sd[i] * null_.back().sd[i] / replicates;
  }
  for (size_t i = 0; i < var.size(); ++i) sigma_.push_back(std::sqrt(sigma_lab_[i] * sigma_lab_[i] + var[i] / design.data_seeds));
}

const Effect& EngineTwinGenerator::effect(const std::string& name) const {
  if (const Effect* e = find_effect(spec_.effects, name)) return *e;
  throw ConfigError("hidden", "'" + name + "' is not an effect of the twin's spec");
}

std::map<std::string, std::vector<double>> EngineTwinGenerator::effect_values(const std::string& effect_name, double amplitude) const {
  std::map<std::string, std::vector<double>> values;
  if (!effect_name.empty()) {
    std::vector<double> p;
    for (const auto& ep : effect(effect_name).parameters) p.push_back(ep.null_value);
    p[0] = amplitude;
    values[effect_name] = p;
  }
  return values;
}

ModelPrediction EngineTwinGenerator::predict(int replicate, const std::string& effect_name, double amplitude) {
  DiagnosisSpec s = spec_;
  s.seeds = design_.data_seeds;
  s.first_seed = design_.data_first_seed + kRealisationSeedStride * replicate;
  DiagnosisOptions o;
  o.threads = threads_;
  ModelPrediction m = predict_model(s, evaluator_, theta_, effect_values(effect_name, amplitude), o);
  simulated_ += m.simulated;
  m.mean.resize(sigma_lab_.size());  // job targets only (no probes)
  m.sd.resize(sigma_lab_.size());
  return m;
}

ModelPrediction EngineTwinGenerator::observed(int replicate, const std::string& effect_name, double amplitude) const {
  ModelPrediction m = observe_model(spec_, null_.at(static_cast<size_t>(replicate)), effect_values(effect_name, amplitude));
  m.mean.resize(sigma_lab_.size());
  m.sd.resize(sigma_lab_.size());
  return m;
}

std::vector<size_t> EngineTwinGenerator::moved_targets(const Effect& e, const ModelPrediction& null, const ModelPrediction& on) const {
  std::vector<size_t> moved;
  for (size_t i = 0; i < sigma_lab_.size(); ++i) {
    if (e.level == "engine") {
      if (effect_acts_on(spec_, e, i)) moved.push_back(i);
    } else if (std::abs(on.mean[i] - null.mean[i]) > 1e-9 * sigma_[i]) {
      moved.push_back(i);
    }
  }
  return moved;
}

double EngineTwinGenerator::rms_shift(const std::vector<size_t>& moved, const ModelPrediction& null, const ModelPrediction& on,
                                      bool debias, double* peak) const {
  if (moved.empty()) return 0.0;
  double ss = 0.0, mx = 0.0;
  for (size_t i : moved) {
    const double d = (on.mean[i] - null.mean[i]) / sigma_[i];
    mx = std::max(mx, std::abs(d));
    ss += d * d;
    if (debias) ss -= (on.sd[i] * on.sd[i] + null.sd[i] * null.sd[i]) / (design_.data_seeds * sigma_[i] * sigma_[i]);
  }
  if (peak) *peak = mx;
  return std::sqrt(std::max(0.0, ss / static_cast<double>(moved.size())));
}

double search_effect_amplitude(const EffectParameter& a, double magnitude, const std::function<double(double)>& reached) {
  // Regula falsi with the Illinois rule on reached(x) - m over the bracket [lo, hi]; the null
  // reaches 0, so the first steps are the secant through the null from hi, written so that their
  // bits are those of session 21's secant (a run cache then serves its heaps again). An end kept
  // twice in a row has its excess over m halved, so that a curved response (cohesion's, concave;
  // polydispersity's, w^3-like) does not pin the interpolation to one end.
  double lo = a.null_value, hi = a.upper, r_lo = 0.0;
  double amp = a.upper, r = reached(amp);
  if (r < magnitude) return amp;  // the prior ends first
  double r_hi = r, best = amp, best_error = std::abs(r - magnitude);
  int kept = 0;  // +1: hi was replaced last, -1: lo
  for (int it = 0; it < kAmplitudeSteps && best_error > kAmplitudeTolerance * magnitude; ++it) {
    double next = lo + (hi - lo) * (magnitude - r_lo) / (r_hi - r_lo);
    // Outside the bracket (rounding): its midpoint, geometric on a log prior (whose null is above zero).
    if (!(next > lo && next < hi)) next = a.log_scale && lo > 0.0 ? std::sqrt(lo * hi) : 0.5 * (lo + hi);
    amp = next;
    r = reached(amp);
    if (r < magnitude) {
      lo = amp, r_lo = r;
      if (kept == -1) r_hi = magnitude + 0.5 * (r_hi - magnitude);
      kept = -1;
    } else {
      hi = amp, r_hi = r;
      if (kept == 1) r_lo = magnitude - 0.5 * (magnitude - r_lo);
      kept = 1;
    }
    if (std::abs(r - magnitude) < best_error) best = amp, best_error = std::abs(r - magnitude);
  }
  return best;
}

double EngineTwinGenerator::engine_amplitude(const Effect& e, double magnitude) {
  const auto key = std::make_pair(e.name, magnitude);
  if (auto it = amplitude_.find(key); it != amplitude_.end()) return it->second;
  const EffectParameter& a = e.parameters[0];
  const double amp = search_effect_amplitude(a, magnitude, [&](double x) {
    if (progress_) progress_(e.name + ": size at " + std::to_string(x) + " " + a.unit + " (realisation 1's seeds)");
    const ModelPrediction on = predict(0, e.name, x);
    return rms_shift(moved_targets(e, null_[0], on), null_[0], on, true, nullptr);
  });
  amplitude_[key] = amp;
  return amp;
}

EngineTwinData EngineTwinGenerator::data(const std::string& hidden, double magnitude, int replicate) {
  if (replicate < 0 || replicate >= static_cast<int>(null_.size())) throw ConfigError("replicate", "out of range");
  EngineTwinData d;
  d.hidden = hidden;
  d.magnitude = magnitude;
  d.replicate = replicate;
  d.sigma = sigma_;
  const ModelPrediction& null = null_[static_cast<size_t>(replicate)];
  ModelPrediction on = null;
  if (hidden != "none") {
    const Effect& e = effect(hidden);
    const EffectParameter& a = e.parameters[0];
    if (e.level == "observation") {
      // Exact shifts on the null runs: bisection on the amplitude, each step read off the null
      // prediction's stored results (no DEM run, no cache lookup).
      auto shift = [&](double amp) {
        const ModelPrediction p = observed(replicate, hidden, amp);
        return rms_shift(moved_targets(e, null, p), null, p, false, nullptr);
      };
      double lo = a.null_value, hi = a.upper;
      d.amplitude = hi;
      if (shift(hi) > magnitude) {
        for (int it = 0; it < 40; ++it) {
          const double mid = 0.5 * (lo + hi);
          (shift(mid) < magnitude ? lo : hi) = mid;
        }
        d.amplitude = 0.5 * (lo + hi);
      }
    } else {
      d.amplitude = engine_amplitude(e, magnitude);
    }
    if (progress_) progress_(hidden + " at " + std::to_string(magnitude) + " sigma, realisation " + std::to_string(replicate + 1));
    on = e.level == "observation" ? observed(replicate, hidden, d.amplitude) : predict(replicate, hidden, d.amplitude);
    d.moved = moved_targets(e, null, on);
    d.achieved = rms_shift(d.moved, null, on, e.level == "engine", &d.peak);
  }
  d.mean = on.mean;
  d.sd = on.sd;
  return d;
}

json EngineTwinGenerator::diagnosis_spec(const EngineTwinData& d, unsigned long noise_seed, const std::string& without) const {
  json j = design_.spec;
  j["name"] = "engine twin: " + d.hidden + " at " + std::to_string(d.magnitude) + " sigma, realisation " + std::to_string(d.replicate + 1);
  j["incumbent"] = design_.truth;
  j["polish_incumbent"] = true;
  SeededRandom rng(noise_seed);
  json& targets = j["job"]["targets"];
  for (size_t i = 0; i < sigma_lab_.size(); ++i) {
    targets[i]["value"] = d.mean[i] + sigma_lab_[i] * rng.normal();
    targets[i]["sigma"] = sigma_[i];
  }
  if (!without.empty()) {
    json effects = json::array();
    if (j.contains("effects")) {
      for (const auto& e : j["effects"]) {
        const std::string name = e.is_string() ? e.get<std::string>() : e.value("name", std::string());
        if (name != without) effects.push_back(e);
      }
    } else {
      for (const auto& e : effect_library()) if (e.name != without) effects.push_back(e.name);
    }
    j["effects"] = effects;
  }
  return j;
}

TwinReport run_engine_twin_matrix(const EngineTwinDesign& design, Evaluator& evaluator, const EngineTwinOptions& options) {
  const std::vector<std::string> hidden = options.hidden.empty() ? design.hidden : options.hidden;
  const std::vector<double> magnitudes = options.magnitudes.empty() ? design.magnitudes : options.magnitudes;
  EngineTwinGenerator gen(design, evaluator, options.replicates, options.threads, options.data_progress);
  TwinReport rep;
  rep.evaluator = "DEM engine (" + gen.spec().name + ": the data made by the engine's own runs, optimizer/diagnosis/engine_twin.hpp)";
  rep.coefficients = "none (engine data)";
  rep.refits = gen.spec().refits;
  struct Planned {
    std::string truth, hidden;
    double magnitude;
    int replicate;
    unsigned long noise_seed;
  };
  // The reading noise of each twin is seeded by its place in the effect-major plan, and the twins
  // run realisation by realisation: a matrix cut off has every cell at fewer realisations rather
  // than some cells at none, and the order does not change any twin.
  std::vector<Planned> plan;
  auto add = [&](const std::string& truth, const std::string& hidden_effect, double m, int r) {
    plan.push_back({truth, hidden_effect, m, r, options.seed + 7919UL * static_cast<unsigned long>(plan.size())});
  };
  for (const auto& h : hidden)
    for (double m : magnitudes)
      for (int r = 0; r < options.replicates; ++r) add(h, h, m, r);
  if (options.null_twins)
    for (int r = 0; r < options.replicates; ++r) add("none", "none", 0.0, r);
  if (options.missing_twins && !design.missing.empty())
    for (double m : magnitudes)
      for (int r = 0; r < options.replicates; ++r) add("missing", design.missing, m, r);
  std::stable_sort(plan.begin(), plan.end(), [](const Planned& a, const Planned& b) { return a.replicate < b.replicate; });
  std::vector<std::string> verdicts;
  for (const auto& e : gen.spec().effects) verdicts.push_back(e.name);
  int done = 0;
  for (const auto& p : plan) {
    const EngineTwinData d = gen.data(p.hidden, p.magnitude, p.replicate);
    const json j = gen.diagnosis_spec(d, p.noise_seed, p.truth == "missing" ? design.missing : "");
    const DiagnosisSpec spec = parse_diagnosis_spec(j, design.base_dir);
    DiagnosisOptions o;
    o.threads = options.threads;
    o.progress = options.diagnosis_progress;
    TwinCase c;
    c.truth = p.truth;
    c.magnitude = p.magnitude;
    c.achieved = d.achieved;
    c.peak = d.peak;
    c.replicate = p.replicate;
    record_verdict(c, diagnose(spec, evaluator, o));
    rep.cases.push_back(c);
    ++done;
    if (options.progress) options.progress(c, done, static_cast<int>(plan.size()));
    if (options.checkpoint) {
      TwinReport partial = rep;
      summarise_twin_cases(partial, hidden, verdicts, magnitudes);
      partial.data_simulated = gen.simulated();
      options.checkpoint(partial);
    }
  }
  summarise_twin_cases(rep, hidden, verdicts, magnitudes);
  rep.data_simulated = gen.simulated();
  return rep;
}

}  // namespace regocal
