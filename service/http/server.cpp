#include "service/http/server.hpp"

#include <algorithm>
#include <iostream>
#include <limits>
#include <mutex>
#include <sstream>
#include <thread>
#include <unistd.h>
#include <arpa/inet.h>
#include <netinet/in.h>

#include "db/database.hpp"
#include "db/job_store.hpp"
#include "db/measurement_store.hpp"
#include "db/run_store.hpp"
#include "db/simulant_store.hpp"
#include "engine/core/version.hpp"
#include "engine/experiments/experiment.hpp"
#include "service/common/api_client.hpp"
#include "service/http/connection_guard.hpp"
#include "service/http/errors.hpp"
#include "optimizer/diagnosis/diagnosis_markdown.hpp"
#include "service/http/experiment_library.hpp"
#include "service/http/jobs.hpp"
#include "service/http/metrics.hpp"
#include "service/http/router.hpp"
#include "service/http/run_files.hpp"
#include "service/http/simulants.hpp"
#include "service/http/worker_pool.hpp"

namespace regocal::http {

bool is_loopback_address(const std::string& address) {
  if (address == "localhost") return true;
  std::string a = address;
  if (a.size() > 2 && a.front() == '[' && a.back() == ']') a = a.substr(1, a.size() - 2);
  in_addr v4{};
  if (inet_pton(AF_INET, a.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (inet_pton(AF_INET6, a.c_str(), &v6) == 1) {
    if (IN6_IS_ADDR_LOOPBACK(&v6)) return true;
    return IN6_IS_ADDR_V4MAPPED(&v6) && v6.s6_addr[12] == 127;
  }
  return false;
}

const std::map<std::string, std::string>& web_files();  // generated from service/web/ (web_files.cpp.in)

namespace {

// Database connections for request handlers: one per concurrent request, reused. Separate
// connections let WAL readers run beside the workers' writes instead of queueing on one mutex.
class ConnectionPool {
 public:
  explicit ConnectionPool(std::string path) : path_(std::move(path)) {}
  class Lease {
   public:
    Lease(ConnectionPool& p, std::unique_ptr<Database> db) : pool_(p), db_(std::move(db)) {}
    ~Lease() { pool_.release(std::move(db_)); }
    Database& operator*() { return *db_; }

   private:
    ConnectionPool& pool_;
    std::unique_ptr<Database> db_;
  };
  Lease acquire() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!idle_.empty()) {
        auto db = std::move(idle_.back());
        idle_.pop_back();
        return Lease(*this, std::move(db));
      }
    }
    return Lease(*this, std::make_unique<Database>(path_));
  }

 private:
  void release(std::unique_ptr<Database> db) {
    if (!db) return;
    std::lock_guard<std::mutex> lock(mutex_);
    idle_.push_back(std::move(db));
  }
  std::string path_;
  std::mutex mutex_;
  std::vector<std::unique_ptr<Database>> idle_;
};

std::int64_t id_param(const Request& r) {
  const std::string& s = r.path.at("id");
  char* end = nullptr;
  errno = 0;
  long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || errno != 0 || end != s.c_str() + s.size() || v < 1) {
    throw HttpError(400, "id", "must be a positive integer, got '" + s + "'");
  }
  return v;
}

json job_view(const Job& job, bool full, const std::string& collection) {
  json v = job.to_json();
  v["url"] = "/v1/" + collection + "/" + std::to_string(job.id);
  v.erase("worker");
  v.erase("heartbeat_at");
  if (collection == "jobs") {
    v["name"] = job.spec.contains("name") && job.spec["name"].is_string() ? job.spec["name"] : json(nullptr);
  }
  if (!full) {
    v.erase("spec");
    v.erase("result");
  } else if (v["result"].is_object()) {
    v["result"].erase(kPlotSvgsKey);  // served one by one: GET /v1/jobs/{id}/plots/{name}
  }
  return v;
}

json simulation_view(const Job& job) {
  json v = job_view(job, false, "simulations");
  v.erase("simulant");
  v["config"] = job.spec.at("simulation");
  try {
    v["key"] = run_key(canonical_run_form(job.spec.at("simulation")));
  } catch (const std::exception&) {
    v["key"] = nullptr;  // engine changed so that the stored config no longer resolves
  }
  v["cached"] = job.result.is_object() ? job.result.value("cached", false) : false;
  v["result"] = job.result.is_object() && job.result.contains("result") ? job.result["result"] : json(nullptr);
  return v;
}

bool wants_csv(const httplib::Request& req) {
  std::string accept = req.get_header_value("Accept");
  return accept.find("text/csv") != std::string::npos;
}

void read_run_filters(const Query& q, RunQuery& rq) {
  rq.experiment = q.text("experiment");
  rq.simulant = q.text("simulant");
  rq.engine_version = q.text("engine_version");
  if (auto t = q.text("since")) rq.created_from_s = parse_time_s("since", *t);
  if (auto t = q.text("until")) rq.created_until_s = parse_time_s("until", *t);
  for (const auto& p : q.texts("param")) rq.params.push_back(parse_param_range(p));  // ConfigError on "param"
}

}  // namespace

struct Server::Impl {
  ServerOptions options;
  RunFiles run_files;
  Metrics metrics;
  std::unique_ptr<Database> db;  // for start/stop bookkeeping
  std::unique_ptr<ConnectionPool> connections;
  std::unique_ptr<WorkerPool> pool;
  Router router;
  GuardedServer http;
  std::thread http_thread;
  int port = -1;
  bool started = false, stopped = false;
  std::mutex stop_mutex;

  explicit Impl(ServerOptions o)
      : options(with_trimmed_token(std::move(o))),
        run_files(!options.keep_run_files ? "" : options.run_files_dir.empty() ? RunFiles::default_root(options.db_path) : options.run_files_dir),
        router(options.token),
        http(ConnectionLimits{options.request_deadline_s, options.max_connections_per_address}) {
    add_routes();
  }

  // Whitespace is never part of a token; a token of only whitespace is a mistake, not "no token".
  static ServerOptions with_trimmed_token(ServerOptions o) {
    const std::string t = trim_token(o.token);
    if (!o.token.empty() && t.empty()) throw ConfigError("token", "is only whitespace; give a token or none");
    o.token = t;
    return o;
  }

  // The Host values a loopback server answers: its address and localhost at its port, and the
  // configured names with or without it.
  std::vector<std::string> allowed_hosts() const {
    std::string p(1, ':');
    p += std::to_string(port);  // not ":" + ...: GCC 12 warns falsely (-Wrestrict) on that insert
    std::vector<std::string> hosts;
    std::string bound = options.bind_address;
    if (bound.find(':') != std::string::npos && bound.front() != '[') bound = std::string("[").append(bound).append("]");  // IPv6
    hosts.push_back(bound + p);
    for (const std::string h : {"localhost", "127.0.0.1", "[::1]"}) hosts.push_back(h + p);
    for (const auto& n : options.host_names) {
      hosts.push_back(n);
      hosts.push_back(n + p);
    }
    return hosts;
  }

  void add_routes();

  // ---- handlers ----
  void health(const Request&, httplib::Response& res) {
    auto lease = connections->acquire();
    Statement s(*lease, "SELECT coalesce(sum(state = 'queued'), 0), coalesce(sum(state = 'running'), 0) FROM jobs");
    s.step();
    send_json(res, 200, {{"status", "ok"}, {"workers", options.workers}, {"jobs_queued", s.int64(0)}, {"jobs_running", s.int64(1)}});
  }

  void version(const Request&, httplib::Response& res) {
    json names = json::array();
    for (const auto& e : experiments()) names.push_back(e.name);
    auto lease = connections->acquire();
    send_json(res, 200, {{"api", "v1"}, {"engine_version", kEngineVersion}, {"schema_version", (*lease).schema_version()}, {"experiments", names}, {"config_refs", shipped_experiment_names()}});
  }

  void metrics_text(const Request&, httplib::Response& res) {
    auto lease = connections->acquire();
    res.status = 200;
    res.set_content(metrics.render(*lease), "text/plain; version=0.0.4; charset=utf-8");
  }

  void submit_job(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    // Stored with the shipped configs it names inlined: the job stays what it ran if the library changes.
    json body = resolve_config_refs(json_body(r.http));
    validate_calibration_spec(body, options.limits);
    auto lease = connections->acquire();
    std::int64_t id = JobStore(*lease).create(body);
    pool->notify();
    const std::string url = "/v1/jobs/" + std::to_string(id);
    res.set_header("Location", url);
    send_json(res, 202, {{"id", id}, {"url", url}, {"state", "queued"}});
  }

  // Pages of one job kind: the table holds every kind, so a page is filled from as many store
  // pages as needed (the cursor is the last id looked at).
  void list_of_kind(const Request& r, httplib::Response& res, JobKind kind, const std::string& collection) {
    Query q(r.http, {"state", "simulant", "limit", "after"});
    JobQuery jq;
    if (auto s = q.text("state")) jq.state = parse_job_state(*s);
    jq.simulant = q.text("simulant");
    const std::size_t limit = static_cast<std::size_t>(q.integer("limit", 1, 1000).value_or(50));
    if (q.text("after")) jq.before_id = q.integer("after", 1, std::numeric_limits<long>::max());
    auto lease = connections->acquire();
    JobStore store(*lease);
    json out = json::array();
    std::optional<std::int64_t> next;
    while (true) {
      jq.limit = limit - out.size();
      JobPage page = store.list(jq);
      for (const auto& j : page.jobs) {
        if (job_kind(j.spec) != kind) continue;
        json v = job_view(j, false, collection);
        if (kind == JobKind::diagnosis) v["name"] = j.spec["diagnosis"].contains("name") ? j.spec["diagnosis"]["name"] : json(nullptr);
        out.push_back(v);
      }
      next = page.next;
      if (!page.next || out.size() >= limit) break;
      jq.before_id = page.next;
    }
    send_json(res, 200, {{collection, out}, {"next", next ? json(std::to_string(*next)) : json(nullptr)}});
  }
  void list_jobs(const Request& r, httplib::Response& res) { list_of_kind(r, res, JobKind::calibration, "jobs"); }
  void list_diagnoses(const Request& r, httplib::Response& res) { list_of_kind(r, res, JobKind::diagnosis, "diagnoses"); }

  // The report.md `regocal diagnose` writes, from the stored report (diagnosis_markdown).
  void get_diagnosis_report(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    auto lease = connections->acquire();
    Job job = job_of_kind(*lease, id_param(r), JobKind::diagnosis);
    if (job.state != JobState::succeeded || !job.result.is_object()) {
      throw HttpError(404, "id", "diagnosis " + std::to_string(job.id) + " is " + to_string(job.state) + ": its report comes when it succeeds");
    }
    res.status = 200;
    json report = job.result;
    report.erase(kPlotSvgsKey);
    res.set_content(diagnosis_markdown(report), "text/markdown; charset=utf-8");
  }

  // The web page (service/web/, compiled in): GET / and its files. Same-origin only: the policy
  // allows no inline script and no other site, and no other site may frame the page.
  void web_file(const std::string& name, httplib::Response& res) {
    const auto& files = web_files();
    auto it = files.find(name);
    if (it == files.end()) throw HttpError(404, "file", "no page file '" + name + "'");
    const std::string ext = name.substr(name.rfind('.') + 1);
    const char* type = ext == "html" ? "text/html; charset=utf-8" : ext == "js" ? "text/javascript; charset=utf-8"
                     : ext == "css" ? "text/css; charset=utf-8" : "application/octet-stream";
    res.set_header("Content-Security-Policy",
                   "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob:; connect-src 'self'; frame-ancestors 'none'");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Cache-Control", "no-cache");
    res.status = 200;
    res.set_content(it->second, type);
  }
  void web_index(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    web_file("index.html", res);
  }
  void web_asset(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    web_file(r.path.at("file"), res);
  }

  Job job_of_kind(Database& db, std::int64_t id, JobKind kind) {
    auto job = JobStore(db).get(id);
    if (!job || job_kind(job->spec) != kind) {
      const char* what = kind == JobKind::calibration ? "job" : kind == JobKind::simulation ? "simulation" : "diagnosis";
      throw HttpError(404, "id", std::string("no ") + what + " with id " + std::to_string(id));
    }
    return *job;
  }

  // POST /v1/diagnoses: the spec of `regocal diagnose` with the job inline; queued like a job.
  // ?transfer_from=ID: the source of the spec's `transfers`, a succeeded diagnosis (its report is
  // copied into the new job, so the transfer stays reproducible if the source is deleted).
  void submit_diagnosis(const Request& r, httplib::Response& res) {
    Query q(r.http, {"transfer_from"});
    auto source_id = q.integer("transfer_from", 1, std::numeric_limits<long>::max());
    json body = json_body(r.http);
    if (body.is_object() && body.contains("job")) body["job"] = resolve_config_refs(body["job"], "job.");
    validate_diagnosis_spec(body, options.limits);
    auto lease = connections->acquire();
    json spec = diagnosis_job_spec(body);
    if (source_id) {
      if (!body.contains("transfers")) throw HttpError(400, "transfer_from", "given, but the spec has no 'transfers'");
      auto src = JobStore(*lease).get(*source_id);
      if (!src || job_kind(src->spec) != JobKind::diagnosis) throw HttpError(404, "transfer_from", "no diagnosis with id " + std::to_string(*source_id));
      if (src->state != JobState::succeeded) {
        throw HttpError(409, "transfer_from", "diagnosis " + std::to_string(*source_id) + " is " + to_string(src->state) + ", not succeeded");
      }
      spec["transfer_from"] = *source_id;
      spec["transfer_source"] = src->result;
    }
    std::int64_t id = JobStore(*lease).create(spec);
    pool->notify();
    const std::string url = "/v1/diagnoses/" + std::to_string(id);
    res.set_header("Location", url);
    send_json(res, 202, {{"id", id}, {"url", url}, {"state", "queued"}});
  }

  void get_diagnosis(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    auto lease = connections->acquire();
    Job job = job_of_kind(*lease, id_param(r), JobKind::diagnosis);
    json v = job_view(job, false, "diagnoses");
    v["name"] = job.spec["diagnosis"].contains("name") ? job.spec["diagnosis"]["name"] : json(nullptr);
    v["spec"] = job.spec["diagnosis"];
    v["transfer_from"] = job.spec.contains("transfer_from") ? job.spec["transfer_from"] : json(nullptr);
    v["result"] = job.result.is_object() ? job.result : json(nullptr);
    if (v["result"].is_object()) v["result"].erase(kPlotSvgsKey);  // served one by one
    send_json(res, 200, v);
  }

  void get_job(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    auto lease = connections->acquire();
    send_json(res, 200, job_view(job_of_kind(*lease, id_param(r), JobKind::calibration), true, "jobs"));
  }

  // One SVG plot of a succeeded job or diagnosis, by the file name its result lists under "plots".
  void plot_of_kind(const Request& r, httplib::Response& res, JobKind kind) {
    Query(r.http, {});
    auto lease = connections->acquire();
    Job job = job_of_kind(*lease, id_param(r), kind);
    const std::string& name = r.path.at("name");
    if (!job.result.is_object() || !job.result.contains(kPlotSvgsKey)) {
      throw HttpError(404, "id", std::string(kind == JobKind::calibration ? "job " : "diagnosis ") + std::to_string(job.id) + " has no plots (it is " + to_string(job.state) + ", or ran before the server kept them)");
    }
    const json& svgs = job.result[kPlotSvgsKey];
    if (!svgs.contains(name)) {
      std::string known;
      for (auto it = svgs.begin(); it != svgs.end(); ++it) known += (known.empty() ? "" : ", ") + it.key();
      throw HttpError(404, "name", std::string(kind == JobKind::calibration ? "job " : "diagnosis ") + std::to_string(job.id) + " has no plot '" + name + "'; it has: " + known);
    }
    res.status = 200;
    // Opened on its own, an SVG is a document: it may style itself, nothing else.
    res.set_header("Content-Security-Policy", "default-src 'none'; style-src 'unsafe-inline'");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_content(svgs[name].get<std::string>(), "image/svg+xml");
  }
  void get_job_plot(const Request& r, httplib::Response& res) { plot_of_kind(r, res, JobKind::calibration); }
  void get_diagnosis_plot(const Request& r, httplib::Response& res) { plot_of_kind(r, res, JobKind::diagnosis); }

  // DELETE of a job of any kind: a queued one is cancelled at once (200); a running one (202)
  // stops at its next evaluation boundary, and a DEM run in flight at its next step (the workers'
  // watcher raises its stop flag), so a simulation stops too.
  void cancel_of_kind(const Request& r, httplib::Response& res, JobKind kind, const std::string& collection) {
    Query(r.http, {});
    const std::int64_t id = id_param(r);
    auto lease = connections->acquire();
    job_of_kind(*lease, id, kind);
    JobStore store(*lease);
    auto state = store.request_cancel(id);
    Job job = *store.get(id);
    if (*state == JobState::succeeded || *state == JobState::failed) {
      const char* what = kind == JobKind::calibration ? "job" : kind == JobKind::simulation ? "simulation" : "diagnosis";
      throw HttpError(409, "id", std::string(what) + " " + std::to_string(id) +
                                     " has already " + to_string(*state) + "; only queued or running ones can be cancelled");
    }
    json v = kind == JobKind::simulation ? simulation_view(job) : job_view(job, false, collection);
    send_json(res, *state == JobState::running ? 202 : 200, v);
  }
  void cancel_job(const Request& r, httplib::Response& res) { cancel_of_kind(r, res, JobKind::calibration, "jobs"); }
  void cancel_simulation(const Request& r, httplib::Response& res) { cancel_of_kind(r, res, JobKind::simulation, "simulations"); }
  void cancel_diagnosis(const Request& r, httplib::Response& res) { cancel_of_kind(r, res, JobKind::diagnosis, "diagnoses"); }

  void list_runs(const Request& r, httplib::Response& res) {
    const bool csv = wants_csv(r.http);
    Query q(r.http, {"experiment", "simulant", "engine_version", "since", "until", "param", "limit", "after", "full", "input", "result"});
    RunQuery rq;
    read_run_filters(q, rq);
    auto lease = connections->acquire();
    RunStore store(*lease);
    if (csv) {
      if (q.text("after")) throw HttpError(400, "after", "CSV exports are not paged; narrow the filters or raise limit instead");
      if (q.text("full")) throw HttpError(400, "full", "applies to JSON listings; CSV columns are chosen with input= and result=");
      const std::size_t max_rows = static_cast<std::size_t>(q.integer("limit", 1, 100000).value_or(10000));
      std::ostringstream out;
      export_csv(store, rq, CsvColumns{q.texts("input"), q.texts("result")}, out, max_rows);
      res.status = 200;
      res.set_content(out.str(), "text/csv; charset=utf-8");
      return;
    }
    if (!q.texts("input").empty()) throw HttpError(400, "input", "selects CSV columns; send 'Accept: text/csv'");
    if (!q.texts("result").empty()) throw HttpError(400, "result", "selects CSV columns; send 'Accept: text/csv'");
    rq.limit = static_cast<std::size_t>(q.integer("limit", 1, 1000).value_or(100));
    rq.after = q.text("after");
    rq.with_json = q.boolean("full", false);
    // The store names its own fields ("after", "limit"): they are our query parameters too.
    RunPage page = store.query(rq);
    json runs = json::array();
    for (const auto& run : page.runs) runs.push_back(run.to_json(rq.with_json));
    send_json(res, 200, {{"runs", runs}, {"next", page.next ? json(*page.next) : json(nullptr)}});
  }

  void get_run(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    const std::string& key = r.path.at("key");
    const bool hex = !key.empty() && std::all_of(key.begin(), key.end(), [](char c) { return std::isxdigit(static_cast<unsigned char>(c)) && !std::isupper(static_cast<unsigned char>(c)); });
    if (!hex || key.size() < 6 || key.size() > 64) {
      throw HttpError(400, "key", "must be a run key (64 lower-case hex digits) or a unique prefix of at least 6 of them");
    }
    auto lease = connections->acquire();
    RunStore store(*lease);
    auto keys = store.keys_with_prefix(key, 2);
    if (keys.empty()) throw HttpError(404, "key", "no run with key '" + key + "'");
    if (keys.size() > 1 && keys[0] != key) throw HttpError(400, "key", "'" + key + "' matches several runs; give more digits");
    send_json(res, 200, store.lookup(keys[0])->to_json(true));
  }

  void submit_simulation(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    json body = json_body(r.http);
    json canonical = validate_simulation_config(body, options.limits);
    const std::string key = run_key(canonical);
    auto lease = connections->acquire();
    if (auto run = RunStore(*lease).lookup(key)) {
      metrics.cache_lookup(true);
      send_json(res, 200, {{"key", key}, {"cached", true}, {"state", "succeeded"}, {"result", run->results}});
      return;
    }
    std::int64_t id = JobStore(*lease).create(simulation_job_spec(body));
    pool->notify();
    const std::string url = "/v1/simulations/" + std::to_string(id);
    res.set_header("Location", url);
    send_json(res, 202, {{"id", id}, {"url", url}, {"key", key}, {"state", "queued"}});
  }

  void get_simulation(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    auto lease = connections->acquire();
    send_json(res, 200, simulation_view(job_of_kind(*lease, id_param(r), JobKind::simulation)));
  }

  json simulant_view(Database& db, const Simulant& s) {
    json v = s.to_json();
    v["url"] = "/v1/simulants/" + s.name;
    MeasurementQuery mq;
    mq.simulant = s.name;
    json ms = json::array();
    for (const auto& m : MeasurementStore(db).list(mq)) ms.push_back(m.to_json());
    v["measurements"] = ms;
    return v;
  }

  void list_simulants(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    auto lease = connections->acquire();
    json out = json::array();
    for (const auto& s : SimulantStore(*lease).list()) {
      json v = s.to_json();
      v["url"] = "/v1/simulants/" + s.name;
      out.push_back(v);
    }
    send_json(res, 200, {{"simulants", out}});
  }

  void get_simulant(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    auto lease = connections->acquire();
    auto s = SimulantStore(*lease).get(r.path.at("name"));
    if (!s) throw HttpError(404, "name", "no simulant named '" + r.path.at("name") + "'");
    send_json(res, 200, simulant_view(*lease, *s));
  }

  // {"sheet": SHEET} or {"name", "data", "source", "measurements"} (service/http/simulants.hpp):
  // the simulant and its measurements are stored together or not at all.
  void add_simulant(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    SimulantRecord rec = read_simulant_body(json_body(r.http));
    const std::string& name = rec.name;
    const json& data = rec.data;
    const std::string& source = rec.source;
    const std::vector<Measurement>& ms = rec.measurements;
    auto lease = connections->acquire();
    Database& db = *lease;
    SimulantStore simulants(db);
    if (simulants.get(name)) throw HttpError(409, "name", "a simulant named '" + name + "' already exists");
    db.transaction([&] {
      simulants.add(name, data, source);
      if (!ms.empty()) MeasurementStore(db).add_all(ms);
    });
    const std::string url = "/v1/simulants/" + name;
    res.set_header("Location", url);
    send_json(res, 201, simulant_view(db, *simulants.get(name)));
  }

  // A calibration job built from a stored simulant's sheet (service/common/simulant_job.hpp). The
  // same job resubmitted while it is queued, running or finished is that job (200), not a second.
  void calibrate_simulant(const Request& r, httplib::Response& res) {
    Query(r.http, {});
    const json body = r.http.body.empty() ? json::object() : json_body(r.http);
    const std::string name = r.path.at("name");
    auto lease = connections->acquire();
    auto s = SimulantStore(*lease).get(name);
    if (!s) throw HttpError(404, "name", "no simulant named '" + name + "'");
    json job = resolve_config_refs(calibration_job_for_simulant(*s, body));
    validate_calibration_spec(job, options.limits);
    JobStore store(*lease);
    JobQuery q;
    q.simulant = name;
    q.limit = 1000;
    for (std::optional<std::int64_t> next;; q.before_id = next) {
      JobPage page = store.list(q);
      for (const auto& j : page.jobs) {
        if (j.spec != job || j.state == JobState::failed || j.state == JobState::cancelled) continue;
        const std::string url = "/v1/jobs/" + std::to_string(j.id);
        res.set_header("Location", url);
        send_json(res, 200, {{"id", j.id}, {"url", url}, {"state", to_string(j.state)}, {"existing", true}, {"job", job}});
        return;
      }
      if (!(next = page.next)) break;
    }
    const std::int64_t id = store.create(job);
    pool->notify();
    const std::string url = "/v1/jobs/" + std::to_string(id);
    res.set_header("Location", url);
    send_json(res, 201, {{"id", id}, {"url", url}, {"state", "queued"}, {"existing", false}, {"job", job}});
  }
};

void Server::Impl::add_routes() {
  auto bind = [this](void (Impl::*fn)(const Request&, httplib::Response&)) {
    return [this, fn](const Request& r, httplib::Response& res) { (this->*fn)(r, res); };
  };
  // Read routes are open; write routes need the token. A new resource (e.g. /v1/diagnoses) is one
  // line per operation here, a handler, and its entry in docs/openapi.json.
  router.add("GET", "/", false, bind(&Impl::web_index));
  router.add("GET", "/web/{file}", false, bind(&Impl::web_asset));
  router.add("GET", "/v1/health", false, bind(&Impl::health));
  router.add("GET", "/v1/version", false, bind(&Impl::version));
  router.add("GET", "/metrics", false, bind(&Impl::metrics_text));
  router.add("POST", "/v1/jobs", true, bind(&Impl::submit_job));
  router.add("GET", "/v1/jobs", false, bind(&Impl::list_jobs));
  router.add("GET", "/v1/jobs/{id}", false, bind(&Impl::get_job));
  router.add("DELETE", "/v1/jobs/{id}", true, bind(&Impl::cancel_job));
  router.add("GET", "/v1/jobs/{id}/plots/{name}", false, bind(&Impl::get_job_plot));
  router.add("GET", "/v1/runs", false, bind(&Impl::list_runs));
  router.add("GET", "/v1/runs/{key}", false, bind(&Impl::get_run));
  router.add("POST", "/v1/simulations", true, bind(&Impl::submit_simulation));
  router.add("GET", "/v1/simulations/{id}", false, bind(&Impl::get_simulation));
  router.add("DELETE", "/v1/simulations/{id}", true, bind(&Impl::cancel_simulation));
  add_run_file_routes(router, run_files, [this](const std::function<void(Database&)>& use) { auto lease = connections->acquire(); use(*lease); });
  router.add("POST", "/v1/diagnoses", true, bind(&Impl::submit_diagnosis));
  router.add("GET", "/v1/diagnoses", false, bind(&Impl::list_diagnoses));
  router.add("GET", "/v1/diagnoses/{id}/report.md", false, bind(&Impl::get_diagnosis_report));
  router.add("GET", "/v1/diagnoses/{id}/plots/{name}", false, bind(&Impl::get_diagnosis_plot));
  router.add("GET", "/v1/diagnoses/{id}", false, bind(&Impl::get_diagnosis));
  router.add("DELETE", "/v1/diagnoses/{id}", true, bind(&Impl::cancel_diagnosis));
  router.add("GET", "/v1/simulants", false, bind(&Impl::list_simulants));
  router.add("POST", "/v1/simulants", true, bind(&Impl::add_simulant));
  router.add("GET", "/v1/simulants/{name}", false, bind(&Impl::get_simulant));
  router.add("POST", "/v1/simulants/{name}/calibrations", true, bind(&Impl::calibrate_simulant));
}

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  ServerOptions& o = impl_->options;
  if (o.db_path.empty() || o.db_path == ":memory:") {
    throw ConfigError("--db", "needs a database file (workers and requests open their own connections to it)");
  }
  if (!is_loopback_address(o.bind_address) && o.token.empty()) {
    throw ConfigError("--bind", "'" + o.bind_address + "' is not a loopback address: set a token (REGOCAL_TOKEN or --token-file) before serving beyond this machine");
  }
  if (o.port < 0 || o.port > 65535) throw ConfigError("--port", "must be in [0, 65535]");
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (o.workers < 0) throw ConfigError("--workers", "must be >= 0 (0 = one per core)");
  // More workers than cores would only make every evaluation slower.
  o.workers = o.workers == 0 ? cores : std::min(o.workers, cores);
  if (o.threads_per_job <= 0) o.threads_per_job = std::max(1, cores / o.workers);
  if (o.http_threads < 1) o.http_threads = 1;
  if (!(o.request_deadline_s > 0)) throw ConfigError("--request-deadline-s", "must be > 0 s");
  if (o.max_connections_per_address < 1) throw ConfigError("--max-connections-per-address", "must be >= 1");
}

Server::~Server() { stop(); }

void Server::start() {
  Impl& s = *impl_;
  if (s.started) return;
  s.db = std::make_unique<Database>(s.options.db_path);
  s.connections = std::make_unique<ConnectionPool>(s.options.db_path);
  // Alone on this database: jobs left running by a killed server go back to the queue.
  std::size_t requeued = JobStore(*s.db).requeue_interrupted();
  if (requeued > 0) std::cerr << "regocal serve: requeued " << requeued << " interrupted job(s)\n";

  WorkerPoolOptions wo;
  wo.db_path = s.options.db_path;
  wo.workers = s.options.workers;
  wo.threads_per_job = s.options.threads_per_job;
  wo.idle_poll_s = s.options.idle_poll_s;
  wo.limits = s.options.limits;
  wo.name = "serve-" + std::to_string(::getpid());
  wo.run_files_dir = s.run_files.root();
  s.run_files.remove_stale_partials();  // of a server killed mid-run
  s.pool = std::make_unique<WorkerPool>(wo, s.metrics,
                                        std::map<JobKind, JobRunner>{{JobKind::calibration, run_calibration_job},
                                                                     {JobKind::simulation, run_simulation_job},
                                                                     {JobKind::diagnosis, run_diagnosis_job}});

  httplib::Server& h = s.http;
  const int http_threads = s.options.http_threads;
  h.new_task_queue = [http_threads] { return new httplib::ThreadPool(static_cast<size_t>(http_threads)); };
  h.set_payload_max_length(s.options.limits.max_body_bytes);
  // httplib writes headers and body separately; with Nagle's algorithm the body then waits for the
  // client's delayed ACK (~40 ms on Linux) on every keep-alive response.
  h.set_tcp_nodelay(true);
  h.set_read_timeout(10, 0);
  h.set_write_timeout(10, 0);
  // Errors httplib answers itself (413, 400 for an unparsable request line) get our JSON body too.
  h.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return;
    if (res.status == 413) {
      send_error(res, 413, "", "the request body is larger than this server accepts");
    } else {
      send_error(res, res.status, "", res.status == 400 ? "malformed HTTP request" : "request refused");
    }
  });
  h.set_logger([&s](const httplib::Request&, const httplib::Response& res) { s.metrics.http_request(res.status); });
  auto dispatch = [&s](const httplib::Request& req, httplib::Response& res) { s.router.dispatch(req, res); };
  h.Get(".*", dispatch);
  h.Post(".*", dispatch);
  h.Put(".*", dispatch);
  h.Patch(".*", dispatch);
  h.Delete(".*", dispatch);
  h.Options(".*", dispatch);

  const std::string host = s.options.bind_address == "localhost" ? "127.0.0.1" : s.options.bind_address;
  if (s.options.port == 0) {
    s.port = h.bind_to_any_port(host);
  } else {
    s.port = h.bind_to_port(host, s.options.port) ? s.options.port : -1;
  }
  if (s.port <= 0) throw std::runtime_error("cannot listen on " + s.options.bind_address + ":" + std::to_string(s.options.port));
  if (is_loopback_address(s.options.bind_address)) s.router.set_allowed_hosts(s.allowed_hosts());
  s.pool->start();
  s.http_thread = std::thread([&h] { h.listen_after_bind(); });
  s.started = true;
}

void Server::stop() {
  Impl& s = *impl_;
  std::lock_guard<std::mutex> lock(s.stop_mutex);
  if (!s.started || s.stopped) return;
  s.stopped = true;
  // Runs in flight first: they stop at their next step while the HTTP side winds down, so a
  // SIGTERM ends within seconds even when a run has hours to go.
  s.pool->request_stop();
  s.http.stop();  // no new connections; requests in flight finish
  if (s.http_thread.joinable()) s.http_thread.join();
  s.pool->stop();  // evaluations in flight finish; jobs stop at their next boundary
  try {
    std::size_t n = JobStore(*s.db).requeue_interrupted();
    if (n > 0) std::cerr << "regocal serve: " << n << " running job(s) requeued for the next start\n";
  } catch (const std::exception& e) {
    std::cerr << "regocal serve: could not requeue running jobs (the next start will): " << e.what() << "\n";
  }
}

int Server::port() const { return impl_->port; }
std::string Server::url() const {
  const std::string& a = impl_->options.bind_address;
  return "http://" + (a.find(':') != std::string::npos && a.front() != '[' ? "[" + a + "]" : a) + ":" + std::to_string(impl_->port);
}
int Server::workers() const { return impl_->options.workers; }

std::vector<std::pair<std::string, std::string>> Server::routes() const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& r : impl_->router.routes()) out.push_back({r.method, r.path});
  return out;
}

}  // namespace regocal::http
