#pragma once
// Per-stage timing: a fixed window of the most recent samples (nanoseconds) with p50/p99/p99.9,
// plus a lifetime count and sum for Prometheus. Fixed storage, one short lock per sample.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

namespace toonstage::host {

struct LatencySummary {
  std::uint64_t count = 0;                                 // lifetime samples
  double sum_s = 0;                                        // lifetime sum, seconds
  double p50_ms = 0, p99_ms = 0, p999_ms = 0, max_ms = 0;  // over the window
  std::size_t window = 0;                                  // samples the percentiles are over
};

class LatencyStats {
 public:
  explicit LatencyStats(std::size_t window = 4096);
  void add(std::int64_t ns);
  LatencySummary summary() const;
  void reset();

 private:
  mutable std::mutex mutex_;
  std::vector<std::int64_t> ring_;
  std::size_t next_ = 0;
  std::size_t filled_ = 0;
  std::uint64_t count_ = 0;
  long double sum_ns_ = 0;
};

// {"count", "p50_ms", "p99_ms", "p999_ms", "max_ms"}: how /api/status shows a summary.
nlohmann::json to_json(const LatencySummary& s);

// The Prometheus summary lines of one series: `metric{labels,quantile="0.5"} seconds` for
// p50/p99/p99.9, then `_sum` and `_count` (HELP/TYPE are the caller's).
std::string prometheus_summary(const std::string& metric, const std::string& labels,
                               const LatencySummary& s);

}  // namespace toonstage::host
