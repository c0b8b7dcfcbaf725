#include "service/common/sweep.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "engine/io/svg_plot.hpp"
#include "service/common/run_output.hpp"

namespace regocal {

namespace {

const char* kAngles[] = {"h_over_r", "bottom", "top", "side_left", "side_right"};

std::string value_text(const json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); }

std::string point_dir(const SweepSpec& spec, const SweepPoint& p) {
  std::string v = value_text(p.value);
  for (char& ch : v)
    if (ch == '/' || ch == ' ' || ch == '"') ch = '_';
  return spec.out_dir + "/points/" + v + "_seed" + std::to_string(p.seed);
}

double number_or_nan(const json& j, const char* key) {
  auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : std::nan("");
}

}  // namespace

std::vector<json> parse_value_list(const std::string& text) {
  std::vector<json> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    json v = json::parse(item, nullptr, false);
    out.push_back(v.is_discarded() ? json(item) : v);
  }
  return out;
}

std::vector<SweepPoint> plan_sweep(const SweepSpec& spec) {
  if (spec.param.empty()) throw ConfigError("param", "the swept field is required (--param dotted.key)");
  if (spec.values.empty()) throw ConfigError("values", "at least one value is required (--values a,b,c)");
  std::vector<long> seeds = spec.seeds;
  if (seeds.empty()) seeds.push_back(spec.base_config.value("seed", 1L));
  std::vector<SweepPoint> points;
  for (const auto& v : spec.values) {
    for (long s : seeds) {
      SweepPoint p;
      p.value = v;
      p.seed = s;
      p.config = spec.base_config;
      apply_override(p.config, spec.param, v);
      p.config["seed"] = s;
      canonical_run_form(p.config);  // throws ConfigError naming the field when a value is out of range
      points.push_back(std::move(p));
    }
  }
  return points;
}

std::vector<SweepPoint> run_sweep(const SweepSpec& spec, Evaluator& evaluator, const RunContext& context) {
  std::vector<SweepPoint> points = plan_sweep(spec);
  const int total = context.threads > 0 ? context.threads
                                        : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  auto store = [&](SweepPoint& p, const Evaluation& e) {
    p.result = e.result;
    p.cached = e.cached;
    if (!spec.out_dir.empty()) {
      ensure_directory(point_dir(spec, p));
      write_json_file(point_dir(spec, p) + "/result.json", e.result);
    }
  };
  if (spec.use_batch) {
    std::vector<json> configs;
    for (const auto& p : points) configs.push_back(p.config);
    RunContext ctx = context;
    ctx.threads = total;
    std::vector<Evaluation> results = evaluator.evaluate_batch(configs, ctx);
    for (size_t i = 0; i < points.size(); ++i) store(points[i], results[i]);
    return points;
  }
  const int jobs = std::max(1, std::min<int>(spec.jobs, static_cast<int>(points.size())));
  std::atomic<size_t> next{0};
  std::mutex mutex;  // guards progress output and file writes of the shared folder
  auto worker = [&] {
    for (size_t i = next++; i < points.size(); i = next++) {
      SweepPoint& p = points[i];
      RunContext ctx = context;
      ctx.threads = std::max(1, total / jobs);
      if (!spec.out_dir.empty()) {
        std::lock_guard<std::mutex> g(mutex);
        ensure_directory(point_dir(spec, p));
        ctx.output_dir = point_dir(spec, p);
      }
      const std::string label = spec.param + "=" + value_text(p.value) + " seed " + std::to_string(p.seed);
      if (context.progress) {
        ctx.progress = [&, label](const Progress& pr) {
          std::lock_guard<std::mutex> g(mutex);
          Progress q = pr;
          q.message = label + ": " + pr.message;
          context.progress(q);
        };
      }
      try {
        Evaluation e = evaluator.evaluate(p.config, ctx);
        std::lock_guard<std::mutex> g(mutex);
        store(p, e);
      } catch (const SimulationError& ex) {
        p.error = ex.what();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int j = 1; j < jobs; ++j) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  return points;
}

void write_sweep_csv(const std::string& path, const SweepSpec& spec, const std::vector<SweepPoint>& points) {
  std::ostringstream o;
  o.precision(10);
  o << spec.param << ",seed,valid";
  for (const char* a : kAngles) o << ",angle_" << a << "_deg";
  o << ",heap_height_m,base_radius_m,particles_kept,particles_lost,steps,simulated_s,wall_s,cached,error\n";
  for (const auto& p : points) {
    const json& r = p.result;
    // A failed point has no result (null): its row says so in `error`, with empty numbers.
    o << value_text(p.value) << "," << p.seed << "," << (r.is_object() && r.value("valid", false) ? 1 : 0);
    const json angles = r.is_object() ? r.value("angles_deg", json::object()) : json::object();
    for (const char* a : kAngles) o << "," << number_or_nan(angles, a);
    if (r.is_object()) {
      o << "," << number_or_nan(r, "heap_height_m") << "," << number_or_nan(r, "base_radius_m") << ","
        << r.value("particles_kept", 0L) << "," << r.value("particles_lost", 0L) << "," << r.value("steps", 0L) << ","
        << number_or_nan(r, "simulated_s") << "," << number_or_nan(r, "wall_s");
    } else {
      o << ",nan,nan,0,0,0,nan,nan";
    }
    std::string err = p.error;
    std::replace(err.begin(), err.end(), ',', ';');
    std::replace(err.begin(), err.end(), '\n', ' ');
    o << "," << (p.cached ? 1 : 0) << "," << err << "\n";
  }
  write_text_file(path, o.str());
}

void write_sweep_svgs(const std::string& dir, const SweepSpec& spec, const std::vector<SweepPoint>& points) {
  bool numeric = true;
  for (const auto& v : spec.values) numeric = numeric && v.is_number();
  for (const char* a : kAngles) {
    PlotSeries mean, each;
    mean.label = "mean over seeds (bars: min-max)";
    each.label = "each seed";
    mean.markers = true;
    each.line = false;
    each.markers = true;
    for (size_t k = 0; k < spec.values.size(); ++k) {
      const double x = numeric ? spec.values[k].get<double>() : static_cast<double>(k);
      std::vector<double> ys;
      for (const auto& p : points) {
        if (p.value != spec.values[k] || !p.result.is_object()) continue;
        const double y = number_or_nan(p.result.value("angles_deg", json::object()), a);
        if (std::isfinite(y)) ys.push_back(y), each.x.push_back(x), each.y.push_back(y);
      }
      if (ys.empty()) continue;
      double m = 0;
      for (double y : ys) m += y;
      m /= ys.size();
      const auto [lo, hi] = std::minmax_element(ys.begin(), ys.end());
      mean.x.push_back(x);
      mean.y.push_back(m);
      // Symmetric bar of the larger half-spread, so the bar always covers every seed.
      mean.y_error.push_back(std::max(m - *lo, *hi - m));
    }
    Plot plot;
    plot.title = std::string("angle of repose (") + a + ") vs " + spec.param;
    plot.x_label = numeric ? spec.param : spec.param + " (index of value)";
    plot.y_label = std::string("angle ") + a + " [deg]";
    plot.series = {mean, each};
    write_svg(plot, dir + "/angle_" + a + ".svg");
  }
}

}  // namespace regocal
