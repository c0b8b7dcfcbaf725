#pragma once
// Process-wide counters of one Server, rendered in the Prometheus text exposition format (0.0.4).
// Job counts by state are read from the database when scraped, so they cover every process on it.
#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>

namespace regocal {
class Database;
}

namespace regocal::http {

class Metrics {
 public:
  void dem_evaluation(double seconds, bool ok);  // one inner (simulated) evaluation finished
  void cache_lookup(bool hit);                   // one evaluation requested through the cache
  void http_request(int status);
  std::string render(Database& db) const;

  // Upper bounds of the evaluation-time histogram buckets in seconds (plus +Inf).
  static constexpr std::array<double, 10> kBuckets = {0.1, 0.3, 1, 3, 10, 30, 100, 300, 1000, 3000};

 private:
  std::atomic<std::uint64_t> dem_ok_{0}, dem_failed_{0}, hits_{0}, misses_{0};
  mutable std::mutex mutex_;  // guards the histogram and the status map
  std::array<std::uint64_t, kBuckets.size()> bucket_counts_{};
  std::uint64_t seconds_count_ = 0;
  double seconds_sum_ = 0.0;
  std::map<int, std::uint64_t> http_by_status_;
};

}  // namespace regocal::http
