#include "sim/sync/simulated_gpio.hpp"

#include <cerrno>
#include <cmath>
#include <thread>

namespace toonstage::sim {

SimulatedGpioLine::SimulatedGpioLine(SimGpioOptions options) : options_(std::move(options)) {}

int SimulatedGpioLine::request_output(const std::string& chip, unsigned, const std::string&,
                                      int initial) {
  std::lock_guard lock(state_->mutex);
  if (chip != "sim") return -ENOENT;
  if (state_->failed) return -ENODEV;
  state_->requested = true;
  value_ = initial;
  return 0;
}

int SimulatedGpioLine::request_edges(const std::string& chip, unsigned, const std::string&,
                                     bool both) {
  std::lock_guard lock(state_->mutex);
  if (chip != "sim") return -ENOENT;
  if (state_->failed) return -ENODEV;
  state_->requested = true;
  both_ = both;
  start_ = stage::monotonic_now_ns();
  k_ = 0;
  pending_falling_ = false;
  return 0;
}

int SimulatedGpioLine::set_value(int value) {
  std::function<void(std::uint64_t, stage::Nanos)> notify;
  const stage::Nanos t = stage::monotonic_now_ns();
  std::uint64_t count = 0;
  {
    std::lock_guard lock(state_->mutex);
    if (!state_->requested) return -EPERM;
    if (state_->failed) return -ENODEV;
    if (value != value_) {
      if (state_->levels.size() < options_.max_log) state_->levels.push_back({value, t});
      if (value == 1) {
        count = rising_++;
        notify = options_.on_rising;
        if (options_.unplug_after && rising_ >= options_.unplug_after) {
          state_->failed = true;
          options_.unplug_after = 0;
        }
      }
    }
    value_ = value;
  }
  if (notify) notify(count, t);
  return 0;
}

int SimulatedGpioLine::wait_edge(int timeout_ms) {
  const stage::Nanos end =
      stage::monotonic_now_ns() + static_cast<stage::Nanos>(timeout_ms) * 1'000'000;
  const double period = 1e9 / options_.generator_hz;
  for (;;) {
    {
      std::lock_guard lock(state_->mutex);
      if (state_->failed) return -ENODEV;
      const stage::Nanos now = stage::monotonic_now_ns();
      if (pending_falling_ && both_ && now >= falling_at_) return 1;
      const stage::Nanos due =
          start_ + static_cast<stage::Nanos>(std::llround(static_cast<double>(k_) * period));
      if (now >= due) {
        if (options_.missing.count(k_)) {
          ++k_;  // this pulse never reaches the line
          continue;
        }
        return 1;
      }
      if (now >= end) return 0;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
}

int SimulatedGpioLine::read_edge(drivers::GpioEdge* e) {
  std::lock_guard lock(state_->mutex);
  if (state_->failed) return -ENODEV;
  const double period = 1e9 / options_.generator_hz;
  if (pending_falling_ && both_ && stage::monotonic_now_ns() >= falling_at_) {
    pending_falling_ = false;
    e->rising = false;
    e->timestamp_ns = falling_at_;
    return 0;
  }
  e->rising = true;
  e->timestamp_ns =
      start_ + static_cast<stage::Nanos>(std::llround(static_cast<double>(k_) * period));
  ++k_;
  ++state_->generated;
  pending_falling_ = true;
  falling_at_ = e->timestamp_ns + static_cast<stage::Nanos>(period / 4);
  if (options_.unplug_after && ++edges_ >= options_.unplug_after) {
    state_->failed = true;  // one unplug; a replug (failed = false) stays up
    options_.unplug_after = 0;
  }
  return 0;
}

void SimulatedGpioLine::release() {
  std::lock_guard lock(state_->mutex);
  state_->requested = false;
}

std::unique_ptr<drivers::SyncLine> make_sim_sync_line(
    drivers::GpioSyncOptions options, SimGpioOptions sim,
    std::shared_ptr<SimulatedGpioLine::State>* state) {
  options.backend = "sim";
  options.chip = "sim";
  auto line = std::make_unique<SimulatedGpioLine>(std::move(sim));
  if (state) *state = line->state();
  return std::make_unique<drivers::GpioSyncLine>(std::move(options), std::move(line));
}

}  // namespace toonstage::sim
