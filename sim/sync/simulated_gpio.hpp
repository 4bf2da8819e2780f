#pragma once
// A simulated GPIO line behind the sync backend's GpioLineApi seam (this machine has no GPIO
// chip; gpio-sim cannot be loaded). As an output it records every level change (and can fan the
// rising edges out to simulated cameras' trigger inputs); as an input it is an external pulse
// generator at a set rate, with missing pulses and an unplug as faults. The "sim" sync backend
// is the real GpioSyncLine logic over this line.
#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <vector>

#include "drivers/sync/sync_line.hpp"

namespace toonstage::sim {

struct SimGpioOptions {
  double generator_hz = 30.0;       // input mode: the external generator's rate
  std::set<std::uint64_t> missing;  // generator pulses that never arrive
  std::uint64_t unplug_after = 0;   // edges before the line fails with ENODEV (0: never)
  std::size_t max_log = 4096;       // output mode: level changes kept
  // Output mode: called on every rising edge (pulse count, time), e.g. to trigger sim cameras.
  std::function<void(std::uint64_t, stage::Nanos)> on_rising;
};

class SimulatedGpioLine final : public drivers::GpioLineApi {
 public:
  explicit SimulatedGpioLine(SimGpioOptions options);
  int request_output(const std::string& chip, unsigned offset, const std::string& consumer,
                     int initial) override;
  int request_edges(const std::string& chip, unsigned offset, const std::string& consumer,
                    bool both) override;
  int set_value(int value) override;
  int wait_edge(int timeout_ms) override;
  int read_edge(drivers::GpioEdge* edge) override;
  void release() override;
  std::string chip_label() const override { return "toonstage simulated GPIO"; }

  struct Level {
    int value;
    stage::Nanos t;
  };
  // Shared state a test can inspect after the line was moved into a GpioSyncLine.
  struct State {
    std::mutex mutex;
    std::vector<Level> levels;
    bool requested = false;
    bool failed = false;
    std::uint64_t generated = 0;
  };
  std::shared_ptr<State> state() const { return state_; }

 private:
  SimGpioOptions options_;
  std::shared_ptr<State> state_ = std::make_shared<State>();
  bool both_ = false;
  int value_ = 0;
  std::uint64_t rising_ = 0;
  stage::Nanos start_ = 0;
  std::uint64_t k_ = 0;  // generator pulses due so far
  bool pending_falling_ = false;
  stage::Nanos falling_at_ = 0;
  std::uint64_t edges_ = 0;
};

// The "sim" sync backend: GpioSyncLine over a SimulatedGpioLine. `state`, if given, receives
// the line's shared state.
std::unique_ptr<drivers::SyncLine> make_sim_sync_line(
    drivers::GpioSyncOptions options, SimGpioOptions sim = {},
    std::shared_ptr<SimulatedGpioLine::State>* state = nullptr);

}  // namespace toonstage::sim
