#include "firmware-host/daemon/latency_stats.hpp"

#include <algorithm>
#include <sstream>

namespace toonstage::host {

LatencyStats::LatencyStats(std::size_t window) : ring_(window == 0 ? 1 : window) {}

void LatencyStats::add(std::int64_t ns) {
  if (ns < 0) ns = 0;
  std::lock_guard lock(mutex_);
  ring_[next_] = ns;
  next_ = (next_ + 1) % ring_.size();
  if (filled_ < ring_.size()) ++filled_;
  ++count_;
  sum_ns_ += static_cast<long double>(ns);
}

LatencySummary LatencyStats::summary() const {
  std::vector<std::int64_t> v;
  LatencySummary s;
  {
    std::lock_guard lock(mutex_);
    v.assign(ring_.begin(), ring_.begin() + static_cast<std::ptrdiff_t>(filled_));
    s.count = count_;
    s.sum_s = static_cast<double>(sum_ns_ * 1e-9L);
  }
  s.window = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  // Nearest-rank percentiles.
  auto at = [&](double q) {
    std::size_t k = static_cast<std::size_t>(q * static_cast<double>(v.size()));
    if (k >= v.size()) k = v.size() - 1;
    return static_cast<double>(v[k]) * 1e-6;
  };
  s.p50_ms = at(0.50);
  s.p99_ms = at(0.99);
  s.p999_ms = at(0.999);
  s.max_ms = static_cast<double>(v.back()) * 1e-6;
  return s;
}

void LatencyStats::reset() {
  std::lock_guard lock(mutex_);
  next_ = filled_ = 0;
  count_ = 0;
  sum_ns_ = 0;
}

nlohmann::json to_json(const LatencySummary& s) {
  return {{"count", s.count},
          {"p50_ms", s.p50_ms},
          {"p99_ms", s.p99_ms},
          {"p999_ms", s.p999_ms},
          {"max_ms", s.max_ms}};
}

std::string prometheus_summary(const std::string& metric, const std::string& labels,
                               const LatencySummary& s) {
  std::ostringstream m;
  for (const auto& [q, v] : {std::pair{"0.5", s.p50_ms}, {"0.99", s.p99_ms}, {"0.999", s.p999_ms}})
    m << metric << "{" << labels << ",quantile=\"" << q << "\"} " << v * 1e-3 << "\n";
  m << metric << "_sum{" << labels << "} " << s.sum_s << "\n";
  m << metric << "_count{" << labels << "} " << s.count << "\n";
  return m.str();
}

}  // namespace toonstage::host
