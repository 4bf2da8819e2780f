#include "drivers/common/device.hpp"

#include <algorithm>
#include <cmath>

namespace toonstage::drivers {

const char* to_string(DeviceState s) {
  switch (s) {
    case DeviceState::kClosed: return "closed";
    case DeviceState::kOpen: return "open";
    case DeviceState::kStreaming: return "streaming";
    case DeviceState::kReconnecting: return "reconnecting";
    case DeviceState::kFailed: return "failed";
  }
  return "unknown";
}

void HealthTracker::on_frame(stage::Nanos host_ns) {
  ++frames_;
  const stage::Nanos prev = last_frame_ns_.exchange(host_ns);
  if (prev > 0 && host_ns >= prev) {
    // EWMA of the arrival interval (~32-frame memory), not of 1/interval: bursty arrivals would
    // bias a mean of instantaneous rates high. fps_ holds the mean interval in ns.
    // The first 32 intervals are a plain running mean, so a short start does not linger.
    const double dt = static_cast<double>(host_ns - prev);
    const double old = fps_.load();
    const double n = static_cast<double>(std::min<std::uint64_t>(intervals_++ + 1, 32));
    fps_.store(old + (dt - old) / n);
  }
}

void HealthTracker::on_error(const std::string& message) {
  ++errors_;
  std::lock_guard lock(mutex_);
  last_error_ = message;
}

void HealthTracker::set_counter(const std::string& name, std::uint64_t value) {
  std::lock_guard lock(mutex_);
  counters_[name] = value;
}

void HealthTracker::add_counter(const std::string& name, std::uint64_t n) {
  std::lock_guard lock(mutex_);
  counters_[name] += n;
}

void HealthTracker::reset() {
  frames_ = drops_ = duplicates_ = late_ = errors_ = reconnects_ = 0;
  last_frame_ns_ = 0;
  fps_ = 0.0;
  intervals_ = 0;
  std::lock_guard lock(mutex_);
  last_error_.clear();
  counters_.clear();
}

Health HealthTracker::snapshot() const {
  Health h;
  h.state = state_.load();
  h.frames = frames_.load();
  h.drops = drops_.load();
  h.duplicates = duplicates_.load();
  h.late = late_.load();
  h.errors = errors_.load();
  h.reconnects = reconnects_.load();
  h.last_frame_ns = last_frame_ns_.load();
  // A stalled stream shows 0 fps rather than its last rate.
  const stage::Nanos now = stage::monotonic_now_ns();
  const double interval = fps_.load();
  h.fps = (h.last_frame_ns > 0 && now - h.last_frame_ns < 1'000'000'000 && interval > 0)
              ? 1e9 / interval
              : 0.0;
  std::lock_guard lock(mutex_);
  h.last_error = last_error_;
  h.counters = counters_;
  return h;
}

}  // namespace toonstage::drivers
