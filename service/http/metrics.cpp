#include "service/http/metrics.hpp"

#include <sstream>

#include "db/database.hpp"
#include "db/job_store.hpp"

namespace regocal::http {

void Metrics::dem_evaluation(double seconds, bool ok) {
  (ok ? dem_ok_ : dem_failed_).fetch_add(1);
  std::lock_guard<std::mutex> lock(mutex_);
  for (size_t i = 0; i < kBuckets.size(); ++i) {
    if (seconds <= kBuckets[i]) ++bucket_counts_[i];  // cumulative buckets, as Prometheus wants
  }
  ++seconds_count_;
  seconds_sum_ += seconds;
}

void Metrics::cache_lookup(bool hit) { (hit ? hits_ : misses_).fetch_add(1); }

void Metrics::http_request(int status) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++http_by_status_[status];
}

std::string Metrics::render(Database& db) const {
  std::map<std::string, std::int64_t> by_state;
  for (JobState s : {JobState::queued, JobState::running, JobState::succeeded, JobState::failed, JobState::cancelled}) {
    by_state[to_string(s)] = 0;
  }
  {
    Statement st(db, "SELECT state, count(*) FROM jobs GROUP BY state");
    while (st.step()) by_state[st.text(0)] = st.int64(1);
  }
  std::ostringstream o;
  o.precision(17);
  o << "# HELP regocal_jobs Jobs in the queue database by state (calibrations and simulations).\n"
       "# TYPE regocal_jobs gauge\n";
  for (const auto& [state, n] : by_state) o << "regocal_jobs{state=\"" << state << "\"} " << n << "\n";
  o << "# HELP regocal_dem_evaluations_total DEM evaluations simulated by this process.\n"
       "# TYPE regocal_dem_evaluations_total counter\n"
       "regocal_dem_evaluations_total{outcome=\"ok\"} "
    << dem_ok_.load() << "\nregocal_dem_evaluations_total{outcome=\"failed\"} " << dem_failed_.load() << "\n";
  o << "# HELP regocal_cache_hits_total Evaluations served from the run cache.\n"
       "# TYPE regocal_cache_hits_total counter\n"
       "regocal_cache_hits_total "
    << hits_.load() << "\n";
  o << "# HELP regocal_cache_misses_total Evaluations not in the run cache (simulated).\n"
       "# TYPE regocal_cache_misses_total counter\n"
       "regocal_cache_misses_total "
    << misses_.load() << "\n";
  std::lock_guard<std::mutex> lock(mutex_);
  o << "# HELP regocal_evaluation_seconds Wall time of simulated DEM evaluations.\n"
       "# TYPE regocal_evaluation_seconds histogram\n";
  for (size_t i = 0; i < kBuckets.size(); ++i) {
    o << "regocal_evaluation_seconds_bucket{le=\"" << kBuckets[i] << "\"} " << bucket_counts_[i] << "\n";
  }
  o << "regocal_evaluation_seconds_bucket{le=\"+Inf\"} " << seconds_count_ << "\n"
    << "regocal_evaluation_seconds_sum " << seconds_sum_ << "\n"
    << "regocal_evaluation_seconds_count " << seconds_count_ << "\n";
  o << "# HELP regocal_http_requests_total HTTP requests answered, by status code.\n"
       "# TYPE regocal_http_requests_total counter\n";
  for (const auto& [status, n] : http_by_status_) o << "regocal_http_requests_total{code=\"" << status << "\"} " << n << "\n";
  return o.str();
}

}  // namespace regocal::http
