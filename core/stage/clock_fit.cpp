#include "core/stage/clock_fit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace toonstage::stage {

ClockFit::ClockFit(std::size_t window, Nanos step_ns)
    : window_(std::max<std::size_t>(window, 2)), step_ns_(step_ns) {}

void ClockFit::reset() {
  samples_.clear();
  slope_ = 1.0;
  intercept_ = 0.0;
}

void ClockFit::add(Nanos device_ns, Nanos host_ns) {
  if (!samples_.empty()) {
    const double predicted = static_cast<double>(to_host(device_ns));
    const bool backwards = device_ns < samples_.back().device;
    if (backwards ||
        std::abs(static_cast<double>(host_ns) - predicted) > static_cast<double>(step_ns_)) {
      reset();
      ++restarts_;
    }
  }
  samples_.push_back({device_ns, host_ns});
  if (samples_.size() > window_) samples_.pop_front();
  refit();
}

bool ClockFit::ready() const {
  return samples_.size() >= 2 && samples_.back().device - samples_.front().device >= 1'000'000;
}

void ClockFit::refit() {
  device0_ = samples_.front().device;
  const Nanos host0 = samples_.front().host;
  if (ready()) {
    // The slope from the least-delayed sample of each of up to 16 segments of the window: the
    // minima carry far less delay jitter than the raw arrivals (a mean-2 ms exponential delay
    // gives ~70 ppm of slope noise over 4 s by plain least squares, ~5 ppm from the minima).
    const std::size_t n = samples_.size();
    const std::size_t segments = std::clamp<std::size_t>(n / 8, 2, 16);
    std::vector<std::pair<double, double>> pts;
    pts.reserve(segments);
    for (std::size_t g = 0; g < segments; ++g) {
      const std::size_t lo = g * n / segments, hi = (g + 1) * n / segments;
      double best_c = std::numeric_limits<double>::infinity(), bx = 0, by = 0;
      for (std::size_t i = lo; i < hi; ++i) {
        const double x = static_cast<double>(samples_[i].device - device0_);
        const double y = static_cast<double>(samples_[i].host - host0);
        if (y - x < best_c) {
          best_c = y - x;
          bx = x;
          by = y;
        }
      }
      if (hi > lo) pts.emplace_back(bx, by);
    }
    double mx = 0, my = 0;
    for (const auto& [x, y] : pts) {
      mx += x;
      my += y;
    }
    mx /= static_cast<double>(pts.size());
    my /= static_cast<double>(pts.size());
    double sxx = 0, sxy = 0;
    for (const auto& [x, y] : pts) {
      sxx += (x - mx) * (x - mx);
      sxy += (x - mx) * (y - my);
    }
    if (sxx > 0) slope_ = sxy / sxx;
    // A clock runs within a few hundred ppm of the host; anything else is a bad window.
    slope_ = std::clamp(slope_, 1.0 - 1e-3, 1.0 + 1e-3);
  }
  // Lower envelope: the least-delayed sample fixes the offset.
  double best = std::numeric_limits<double>::infinity();
  for (const auto& s : samples_) {
    const double c =
        static_cast<double>(s.host - host0) - slope_ * static_cast<double>(s.device - device0_);
    best = std::min(best, c);
  }
  intercept_ = static_cast<double>(host0) + best;
}

Nanos ClockFit::to_host(Nanos device_ns) const {
  if (samples_.empty()) return device_ns;
  return static_cast<Nanos>(
      std::llround(intercept_ + slope_ * static_cast<double>(device_ns - device0_)));
}

Nanos ClockFit::offset_ns() const {
  if (samples_.empty()) return 0;
  return to_host(samples_.back().device) - samples_.back().device;
}

double ClockFit::median_delay_ns() const {
  if (samples_.empty()) return 0;
  std::vector<double> d;
  d.reserve(samples_.size());
  for (const auto& s : samples_) d.push_back(static_cast<double>(s.host - to_host(s.device)));
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

}  // namespace toonstage::stage
