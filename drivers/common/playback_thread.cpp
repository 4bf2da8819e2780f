#include "drivers/common/playback_thread.hpp"

#include <chrono>
#include <cmath>

namespace toonstage::drivers {

void PlaybackThread::start(std::function<void()> body) {
  stop();
  {
    std::lock_guard lock(mutex_);
    stop_ = false;
    t0_ = stage::monotonic_now_ns();
  }
  thread_ = std::thread(std::move(body));
}

bool PlaybackThread::wait_due(std::uint64_t k, double rate_hz, bool realtime) {
  std::unique_lock lock(mutex_);
  if (realtime) {
    const auto due =
        t0_ + static_cast<stage::Nanos>(std::llround(static_cast<double>(k) * 1e9 / rate_hz));
    // CLOCK_MONOTONIC is steady_clock's clock on Linux.
    cv_.wait_until(lock, std::chrono::steady_clock::time_point(std::chrono::nanoseconds(due)),
                   [this] { return stop_; });
  }
  return !stop_;
}

void PlaybackThread::stop() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

}  // namespace toonstage::drivers
