#pragma once
// The thread of a source that plays a file (markers, a skeleton, a surface sequence): frame k of
// the stream is due at start + k/rate in real time, or at once when the consumer sets the pace.
// stop() wakes a waiting frame and joins, so no frame is delivered after it returns.
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>

#include "core/stage/frames.hpp"

namespace toonstage::drivers {

class PlaybackThread {
 public:
  PlaybackThread() = default;
  ~PlaybackThread() { stop(); }
  PlaybackThread(const PlaybackThread&) = delete;
  PlaybackThread& operator=(const PlaybackThread&) = delete;

  bool running() const { return thread_.joinable(); }
  // Runs `body` on a new thread; the stream's clock starts now.
  void start(std::function<void()> body);
  // For `body`: waits until frame k is due (at once unless `realtime`). False once stop() was
  // called: the body returns.
  bool wait_due(std::uint64_t k, double rate_hz, bool realtime);
  // Idempotent.
  void stop();

 private:
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  stage::Nanos t0_ = 0;
};

}  // namespace toonstage::drivers
