#pragma once
// What every device interface shares: its lifecycle state, its health counters, and the
// reconnection backoff. A driver updates its HealthTracker from its own thread; anyone may take
// a snapshot at any time (lock-free counters, a mutex only for the last error text).
#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>

#include "core/stage/frames.hpp"

namespace toonstage::drivers {

enum class DeviceState {
  kClosed,        // not opened, or closed
  kOpen,          // opened and configured, not streaming
  kStreaming,     // frames flowing
  kReconnecting,  // lost the device, retrying with backoff
  kFailed,        // gave up (or a fatal configuration error); last_error says why
};
const char* to_string(DeviceState s);

// A copy of a device's health at one instant.
struct Health {
  DeviceState state = DeviceState::kClosed;
  double fps = 0.0;                // measured from host arrival times (smoothed)
  std::uint64_t frames = 0;        // frames delivered to the callback
  std::uint64_t drops = 0;         // frames the device produced that never arrived
  std::uint64_t duplicates = 0;    // frames that arrived twice (the copy is not delivered)
  std::uint64_t late = 0;          // frames that arrived out of order (delivered, flagged)
  std::uint64_t errors = 0;        // integrity/protocol/io errors (each also logged)
  std::uint64_t reconnects = 0;    // successful re-opens after a loss
  stage::Nanos last_frame_ns = 0;  // host time of the last delivered frame
  std::string last_error;          // most recent error message, empty if none
  // Backend-specific counters, e.g. "crc_errors", "lost_packets", "telemetry_drops".
  std::map<std::string, std::uint64_t> counters;
};

// Thread-safe accumulator behind Health.
class HealthTracker {
 public:
  void set_state(DeviceState s) { state_.store(s); }
  DeviceState state() const { return state_.load(); }
  // A frame was delivered at host time `host_ns`; updates fps (EWMA over intervals).
  void on_frame(stage::Nanos host_ns);
  void add_drops(std::uint64_t n) { drops_ += n; }
  void remove_drops(std::uint64_t n) { drops_ -= n; }
  void add_duplicate() { ++duplicates_; }
  void add_late() { ++late_; }
  void add_reconnect() { ++reconnects_; }
  // Counts an error and remembers its message.
  void on_error(const std::string& message);
  // Sets (not adds) a backend counter.
  void set_counter(const std::string& name, std::uint64_t value);
  void add_counter(const std::string& name, std::uint64_t n = 1);
  void reset();
  Health snapshot() const;

 private:
  std::atomic<DeviceState> state_{DeviceState::kClosed};
  std::atomic<std::uint64_t> frames_{0}, drops_{0}, duplicates_{0}, late_{0}, errors_{0},
      reconnects_{0};
  std::atomic<stage::Nanos> last_frame_ns_{0};
  std::atomic<double> fps_{0.0};  // smoothed arrival interval, ns
  std::atomic<std::uint64_t> intervals_{0};
  mutable std::mutex mutex_;
  std::string last_error_;
  std::map<std::string, std::uint64_t> counters_;
};

// Exponential backoff for reconnection: initial, doubling, capped; reset after a success.
struct Backoff {
  std::chrono::milliseconds initial{50};
  std::chrono::milliseconds max{2000};
  std::chrono::milliseconds next() {
    auto d = current_.count() == 0 ? initial : std::min(max, current_ * 2);
    current_ = d;
    return d;
  }
  void reset() { current_ = std::chrono::milliseconds{0}; }

 private:
  std::chrono::milliseconds current_{0};
};

// Static facts about an opened device (for `toonstage probe` and /api/status).
struct DeviceInfo {
  std::string backend;  // "usb-hub", "v4l2", ...
  std::string id;       // configured id
  std::string model;    // what the device says it is
  std::string serial;
  std::string firmware;
  std::map<std::string, std::string> details;  // backend-specific facts
};

// One backend a factory can build (drivers/factory: the real ones; sim/stage: the simulated).
struct BackendInfo {
  std::string device_class;  // "markers", "cameras", "sync", "surface"
  std::string name;
  bool compiled_in = true;
  bool simulated = false;
};

}  // namespace toonstage::drivers
