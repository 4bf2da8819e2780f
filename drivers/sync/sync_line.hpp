#pragma once
// The sync line interface: the stage trigger. Either it drives a pulse train at the stage rate
// (kOutput: the cameras' and the hub's trigger inputs hang on it) or it reads edges from an
// external generator with their kernel timestamps (kInput). Each pulse/edge is reported as a
// stage::SyncPulse so the synchroniser can put exact times on trigger counters.
// Backends: "gpiod" (libgpiod 1.6, the v1 API of Debian 12) and "sim" (the same code over a
// simulated line, since this machine has no GPIO chip).
#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "core/common/error.hpp"
#include "core/stage/frames.hpp"
#include "drivers/common/device.hpp"

namespace toonstage::drivers {

enum class SyncMode { kOutput, kInput };

struct SyncSettings {
  SyncMode mode = SyncMode::kOutput;
  double rate_hz = 30.0;           // output: pulse rate; input: expected rate (drop detection)
  double pulse_width_us = 1000.0;  // output: high time
  bool active_low = false;         // output: idle high, pulse low
  bool both_edges = false;         // input: report falling edges too (pulses count rising only)
};

using SyncCallback = std::function<void(const stage::SyncPulse&)>;

class SyncLine {
 public:
  virtual ~SyncLine() = default;
  virtual const std::string& id() const = 0;
  virtual Status open() = 0;
  virtual Status configure(const SyncSettings& settings) = 0;
  // The callback runs on the line's own thread and must not block.
  virtual Status start(SyncCallback on_pulse) = 0;
  virtual void stop() = 0;
  virtual void close() = 0;
  virtual Health health() const = 0;
  virtual DeviceInfo info() const = 0;
};

// The seam between the sync backend and libgpiod: one requested line. Calls return 0 / >= 0 on
// success and -errno on failure, like the library.
struct GpioEdge {
  bool rising = true;
  stage::Nanos timestamp_ns = 0;  // kernel timestamp (CLOCK_MONOTONIC on kernels >= 5.7)
};
class GpioLineApi {
 public:
  virtual ~GpioLineApi() = default;
  virtual int request_output(const std::string& chip, unsigned offset, const std::string& consumer,
                             int initial_value) = 0;
  virtual int request_edges(const std::string& chip, unsigned offset, const std::string& consumer,
                            bool both_edges) = 0;
  virtual int set_value(int value) = 0;
  // 1: an edge is ready, 0: timeout, < 0: -errno.
  virtual int wait_edge(int timeout_ms) = 0;
  virtual int read_edge(GpioEdge* edge) = 0;
  virtual void release() = 0;
  virtual std::string chip_label() const = 0;
};

// libgpiod 1.6 behind GpioLineApi (nullptr when built without libgpiod).
std::unique_ptr<GpioLineApi> make_libgpiod_line();

struct GpioSyncOptions {
  std::string id = "sync0";
  std::string backend = "gpiod";   // reported in DeviceInfo
  std::string chip = "gpiochip0";  // name, path or number (gpiod_chip_open_lookup)
  unsigned line = 17;
  std::string consumer = "toonstaged";
  SyncSettings settings;
  Backoff backoff;
};

class GpioSyncLine final : public SyncLine {
 public:
  GpioSyncLine(GpioSyncOptions options, std::unique_ptr<GpioLineApi> api);
  ~GpioSyncLine() override;
  const std::string& id() const override { return options_.id; }
  Status open() override;
  Status configure(const SyncSettings& settings) override;
  Status start(SyncCallback on_pulse) override;
  void stop() override;
  void close() override;
  Health health() const override;
  DeviceInfo info() const override;

 private:
  Status request();
  void run_output();
  void run_input();
  bool sleep_until(stage::Nanos t);  // false when stopped
  Status recover(const std::string& why);

  GpioSyncOptions options_;
  std::unique_ptr<GpioLineApi> api_;
  HealthTracker health_;
  SyncCallback on_pulse_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  bool requested_ = false;
  // Written by the line's thread, read by health() from any thread.
  std::atomic<std::uint64_t> count_{0};
  std::uint64_t missed_ = 0;
};

struct GpioChipEntry {
  std::string name, label, path;
  unsigned lines = 0;
};
// GPIO character devices (/dev/gpiochip*), empty when there are none or no libgpiod.
std::vector<GpioChipEntry> gpio_list_chips();

}  // namespace toonstage::drivers
