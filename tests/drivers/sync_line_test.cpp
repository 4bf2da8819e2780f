// The sync line contract over the simulated GPIO line (this machine has no GPIO chip: the
// libgpiod calls themselves are covered only by the build and by `toonstage devices`).
#include <gtest/gtest.h>

#include <mutex>
#include <thread>

#include "sim/sync/simulated_gpio.hpp"

namespace toonstage::sim {
namespace {

using namespace std::chrono_literals;

struct Pulses {
  std::mutex mutex;
  std::vector<stage::SyncPulse> got;
  drivers::SyncCallback callback() {
    return [this](const stage::SyncPulse& p) {
      std::lock_guard lock(mutex);
      got.push_back(p);
    };
  }
  std::size_t size() {
    std::lock_guard lock(mutex);
    return got.size();
  }
};

template <typename Pred>
bool wait_for(Pred pred, std::chrono::milliseconds limit = 5s) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(2ms);
  }
  return pred();
}

drivers::GpioSyncOptions options(drivers::SyncMode mode, double hz) {
  drivers::GpioSyncOptions o;
  o.settings.mode = mode;
  o.settings.rate_hz = hz;
  o.settings.pulse_width_us = 500;
  o.backoff.initial = 10ms;
  o.backoff.max = 40ms;
  return o;
}

TEST(SyncLine, OutputDrivesAPulseTrainAndReportsEachPulse) {
  std::shared_ptr<SimulatedGpioLine::State> state;
  std::atomic<int> triggered{0};
  SimGpioOptions so;
  so.on_rising = [&](std::uint64_t, stage::Nanos) { ++triggered; };
  auto line = make_sim_sync_line(options(drivers::SyncMode::kOutput, 200), so, &state);
  Pulses pulses;
  ASSERT_TRUE(line->start(pulses.callback())) << line->health().last_error;
  ASSERT_TRUE(wait_for([&] { return pulses.size() >= 20; }));
  line->stop();
  const auto h = line->health();
  std::lock_guard lock(state->mutex);
  // Every reported pulse is one high-then-low on the line (missed ones are counted, not sent).
  std::size_t highs = 0;
  for (std::size_t i = 0; i < state->levels.size(); ++i) {
    if (state->levels[i].value == 1) {
      ++highs;
      ASSERT_LT(i + 1, state->levels.size());
      EXPECT_EQ(state->levels[i + 1].value, 0);
      EXPECT_GE(state->levels[i + 1].t - state->levels[i].t, 500'000) << "pulse width";
    }
  }
  EXPECT_EQ(highs, pulses.got.size());
  EXPECT_EQ(triggered.load(), static_cast<int>(highs));
  for (std::size_t i = 0; i < pulses.got.size(); ++i) EXPECT_EQ(pulses.got[i].count, i);
  for (std::size_t i = 1; i < pulses.got.size(); ++i)
    EXPECT_GT(pulses.got[i].edge_time_ns, pulses.got[i - 1].edge_time_ns);
  EXPECT_EQ(h.frames, pulses.got.size());
}

TEST(SyncLine, InputReportsGeneratorEdgesAndCountsMissingOnes) {
  SimGpioOptions so;
  so.generator_hz = 250;
  so.missing = {5, 6, 12};
  auto line = make_sim_sync_line(options(drivers::SyncMode::kInput, 250), so);
  Pulses pulses;
  ASSERT_TRUE(line->start(pulses.callback()));
  ASSERT_TRUE(wait_for([&] { return pulses.size() >= 20; }));
  line->stop();
  EXPECT_EQ(line->health().drops, 3u);
  std::vector<std::uint64_t> counts;
  for (const auto& p : pulses.got) counts.push_back(p.count);
  // Counters follow the generator: the missing pulses leave holes.
  EXPECT_EQ(counts[4], 4u);
  EXPECT_EQ(counts[5], 7u);
  EXPECT_EQ(counts[9], 11u);
  EXPECT_EQ(counts[10], 13u);
  for (std::size_t i = 1; i < pulses.got.size(); ++i)
    EXPECT_NEAR(static_cast<double>(pulses.got[i].edge_time_ns - pulses.got[i - 1].edge_time_ns),
                4e6 * static_cast<double>(counts[i] - counts[i - 1]), 1e3);
}

TEST(SyncLine, BothEdgesReportsFallingEdgesWithoutCountingThem) {
  SimGpioOptions so;
  so.generator_hz = 200;
  auto o = options(drivers::SyncMode::kInput, 200);
  o.settings.both_edges = true;
  auto line = make_sim_sync_line(o, so);
  Pulses pulses;
  ASSERT_TRUE(line->start(pulses.callback()));
  ASSERT_TRUE(wait_for([&] { return pulses.size() >= 10; }));
  line->stop();
  for (std::size_t i = 0; i + 1 < 10; i += 2) {
    EXPECT_TRUE(pulses.got[i].rising);
    EXPECT_FALSE(pulses.got[i + 1].rising);
    EXPECT_EQ(pulses.got[i].count, pulses.got[i + 1].count);
  }
}

TEST(SyncLine, SurvivesTheLineGoingAway) {
  std::shared_ptr<SimulatedGpioLine::State> state;
  SimGpioOptions so;
  so.generator_hz = 500;
  so.unplug_after = 5;
  auto line = make_sim_sync_line(options(drivers::SyncMode::kInput, 500), so, &state);
  Pulses pulses;
  ASSERT_TRUE(line->start(pulses.callback()));
  ASSERT_TRUE(
      wait_for([&] { return line->health().state == drivers::DeviceState::kReconnecting; }));
  EXPECT_NE(line->health().last_error.find("No such device"), std::string::npos)
      << line->health().last_error;
  {
    std::lock_guard lock(state->mutex);
    state->failed = false;  // plugged back
  }
  ASSERT_TRUE(wait_for([&] { return line->health().reconnects == 1 && pulses.size() >= 10; }));
  line->close();
}

TEST(SyncLine, AbsentChipIsAClearError) {
  auto o = options(drivers::SyncMode::kOutput, 30);
  drivers::GpioSyncLine line(
      o, std::make_unique<SimulatedGpioLine>(SimGpioOptions{}));  // chip "gpiochip0"
  const Status s = line.open();
  EXPECT_EQ(s.code(), Status::Code::kNotFound);
  EXPECT_NE(s.message().find("gpiochip0:17"), std::string::npos) << s.message();
  o.settings.rate_hz = 0;
  drivers::GpioSyncLine bad(o, std::make_unique<SimulatedGpioLine>(SimGpioOptions{}));
  EXPECT_EQ(bad.open().code(), Status::Code::kInvalidArgument);
}

TEST(SyncLine, RealLibgpiodReportsNoChipsHere) {
  // Not a pass for the hardware path: it only checks the absent case is clean on this machine.
  const auto chips = drivers::gpio_list_chips();
  if (!chips.empty()) GTEST_SKIP() << "this machine has GPIO chips; the absent case does not apply";
  drivers::GpioSyncOptions o;
  drivers::GpioSyncLine line(o, drivers::make_libgpiod_line());
  const Status s = line.open();
  EXPECT_FALSE(s);
  EXPECT_EQ(s.code(), Status::Code::kNotFound) << s.message();
}

}  // namespace
}  // namespace toonstage::sim
