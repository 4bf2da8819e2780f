// The hub session (drivers/) against the hub firmware emulator (sim/): real bytes over a
// socketpair, every injected fault survived, host counters equal to what was injected.
#include "sim/hub/hub_emulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <thread>

#include "drivers/markers/hub/hub_source.hpp"

namespace toonstage::sim {
namespace {

using namespace std::chrono_literals;

// A marker model with exactly known positions: marker i of frame t at (i, t, -t).
MarkerModel ramp_model(int markers) {
  return [markers](double t, std::vector<stage::Marker>& out) {
    out.resize(static_cast<std::size_t>(markers));
    for (int i = 0; i < markers; ++i) {
      out[static_cast<std::size_t>(i)].id = static_cast<std::uint32_t>(i);
      out[static_cast<std::size_t>(i)].position =
          Eigen::Vector3f(static_cast<float>(i), static_cast<float>(t), static_cast<float>(-t));
    }
  };
}

struct Collector {
  std::mutex mutex;
  std::vector<std::shared_ptr<const stage::MarkerFrame>> frames;
  drivers::MarkerCallback callback() {
    return [this](std::shared_ptr<const stage::MarkerFrame> f) {
      std::lock_guard lock(mutex);
      frames.push_back(std::move(f));
    };
  }
  std::size_t size() {
    std::lock_guard lock(mutex);
    return frames.size();
  }
};

template <typename Pred>
bool wait_for(Pred pred, std::chrono::milliseconds limit = 5000ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(2ms);
  }
  return pred();
}

struct Rig {
  std::shared_ptr<HubEmulator> emulator;
  std::unique_ptr<drivers::HubMarkerSource> source;
  Collector collected;
  explicit Rig(HubEmulatorOptions o, drivers::HubSourceOptions so = {}) {
    emulator = std::make_shared<HubEmulator>(std::move(o));
    so.backend = "hub-emulator";
    so.backoff.initial = 20ms;
    so.backoff.max = 100ms;
    source = std::make_unique<drivers::HubMarkerSource>(make_emulator_transport(emulator), so);
  }
  ~Rig() {
    source->close();
    emulator->shutdown();
  }
};

HubEmulatorOptions fast(std::uint64_t frames, int markers = 4) {
  HubEmulatorOptions o;
  o.markers = ramp_model(markers);
  o.realtime = false;
  o.max_frames = frames;
  o.serial = "EMU-TEST";
  return o;
}

TEST(HubEmulator, HandshakeReportsTheHubIdentity) {
  Rig rig(fast(10));
  ASSERT_TRUE(rig.source->open()) << rig.source->health().last_error;
  const auto info = rig.source->info();
  EXPECT_EQ(info.serial, "EMU-TEST");
  EXPECT_EQ(info.model, "toonstage hub emulator");
  EXPECT_EQ(info.firmware, "1.0.0");
  EXPECT_EQ(info.backend, "hub-emulator");
  EXPECT_EQ(rig.source->health().state, drivers::DeviceState::kOpen);
}

TEST(HubEmulator, DeliversEveryFrameWithTheModelsMarkers) {
  Rig rig(fast(50, 3));
  ASSERT_TRUE(rig.source->start(rig.collected.callback()));
  ASSERT_TRUE(wait_for([&] { return rig.collected.size() == 50; }));
  rig.source->stop();
  for (std::size_t k = 0; k < 50; ++k) {
    const auto& f = *rig.collected.frames[k];
    EXPECT_EQ(f.sequence, k);
    EXPECT_EQ(f.source, "hub0");
    ASSERT_EQ(f.markers.size(), 3u);
    const float t = static_cast<float>(k) / 120.0f;
    EXPECT_FLOAT_EQ(f.markers[2].position.x(), 2.0f);
    EXPECT_FLOAT_EQ(f.markers[2].position.y(), t);
    EXPECT_TRUE(f.markers[2].valid());
    // 120 Hz of hub time, rounded to whole microseconds per frame (no accumulated error).
    EXPECT_EQ(f.device_time_us - rig.collected.frames[0]->device_time_us,
              std::llround(static_cast<double>(k) * 1e6 / 120.0));
  }
  const auto h = rig.source->health();
  EXPECT_EQ(h.frames, 50u);
  EXPECT_EQ(h.drops + h.duplicates + h.late + h.errors, 0u);
}

TEST(HubEmulator, DeterministicFaultsAreCountedExactly) {
  auto o = fast(200);
  o.faults.drop = {10, 20, 21};
  o.faults.duplicate = {30, 60};
  o.faults.corrupt = {40, 41};
  o.faults.reorder = {50, 90, 150};
  Rig rig(o);
  ASSERT_TRUE(rig.source->start(rig.collected.callback()));
  ASSERT_TRUE(wait_for([&] { return rig.emulator->counts().generated == 200; }));
  ASSERT_TRUE(wait_for([&] { return rig.collected.size() == 200 - 3 - 2; }));
  std::this_thread::sleep_for(20ms);
  rig.source->stop();
  const auto c = rig.emulator->counts();
  EXPECT_EQ(c.dropped, 3u);
  EXPECT_EQ(c.duplicated, 2u);
  EXPECT_EQ(c.corrupted, 2u);
  EXPECT_EQ(c.reordered, 3u);
  const auto h = rig.source->health();
  EXPECT_EQ(h.drops, c.dropped + c.corrupted);
  EXPECT_EQ(h.duplicates, c.duplicated);
  EXPECT_EQ(h.late, c.reordered);
  EXPECT_EQ(h.counters.at("crc_errors"), c.corrupted);
  EXPECT_EQ(h.errors, c.corrupted);
  EXPECT_EQ(h.frames, 195u);
  EXPECT_EQ(rig.collected.size(), 195u);
  // The late frames are delivered right after their successor.
  EXPECT_EQ(rig.collected.frames[50 - 5]->sequence, 51u);  // 5 = frames lost before 50
  EXPECT_EQ(rig.collected.frames[50 - 5 + 1]->sequence, 50u);
}

TEST(HubEmulator, RandomFaultsAreCountedExactlyToo) {
  auto o = fast(600);
  o.faults.drop_prob = 0.03;
  o.faults.duplicate_prob = 0.03;
  o.faults.corrupt_prob = 0.03;
  o.faults.reorder_prob = 0.03;
  o.faults.seed = 1234;
  Rig rig(o);
  ASSERT_TRUE(rig.source->start(rig.collected.callback()));
  ASSERT_TRUE(wait_for([&] { return rig.emulator->counts().generated == 600; }));
  const auto c = rig.emulator->counts();
  ASSERT_TRUE(wait_for([&] { return rig.collected.size() == 600 - c.dropped - c.corrupted; }));
  rig.source->stop();
  EXPECT_GT(c.dropped * c.duplicated * c.corrupted * c.reordered, 0u) << "every fault occurred";
  const auto h = rig.source->health();
  EXPECT_EQ(h.drops, c.dropped + c.corrupted);
  EXPECT_EQ(h.duplicates, c.duplicated);
  EXPECT_EQ(h.late, c.reordered);
  EXPECT_EQ(h.counters.at("crc_errors"), c.corrupted);
}

TEST(HubEmulator, SurvivesUnplugAndReplug) {
  auto o = fast(120);
  o.faults.unplug = {{40, 150ms}, {80, 50ms}};
  Rig rig(o);
  ASSERT_TRUE(rig.source->start(rig.collected.callback()));
  ASSERT_TRUE(wait_for([&] { return rig.collected.size() == 120; }))
      << rig.collected.size() << " frames, " << rig.source->health().last_error << " state "
      << drivers::to_string(rig.source->health().state) << " generated "
      << rig.emulator->counts().generated << " sent " << rig.emulator->counts().sent << " dup "
      << rig.source->health().duplicates << " late " << rig.source->health().late << " drops "
      << rig.source->health().drops;
  const auto h = rig.source->health();
  EXPECT_EQ(rig.emulator->counts().unplugs, 2u);
  EXPECT_EQ(h.reconnects, 2u);
  EXPECT_EQ(h.state, drivers::DeviceState::kStreaming);
  EXPECT_EQ(h.drops, 0u);
  EXPECT_GE(h.errors, 2u);  // each loss is reported
  EXPECT_NE(h.last_error.find("end of stream"), std::string::npos) << h.last_error;
  // The replugged hub restarts its frame counter.
  EXPECT_EQ(rig.collected.frames[41]->sequence, 0u);
}

TEST(HubEmulator, ReportsTheHubsRefusalOfABadRate) {
  drivers::HubSourceOptions so;
  so.settings.rate_hz = 0.5;  // below the hub's 1 Hz minimum: the hub answers Error
  Rig rig(fast(1), so);
  const Status s = rig.source->open();
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("hub refused SetRate"), std::string::npos) << s.message();
  EXPECT_EQ(rig.emulator->counts().bad_commands, 1u);
}

TEST(HubEmulator, AbsentHubIsAClearError) {
  auto o = fast(1);
  o.markers = nullptr;  // an emulator that cannot be plugged in
  Rig rig(o);
  const Status s = rig.source->open();
  EXPECT_FALSE(s);
  EXPECT_NE(s.message().find("no marker model"), std::string::npos);
}

TEST(HubEmulator, TimeSyncTracksADriftingHubClock) {
  HubEmulatorOptions o;
  o.markers = ramp_model(1);
  o.faults.clock_offset_us = 5'000'000;
  o.faults.clock_drift_ppm = 250;
  drivers::HubSourceOptions so;
  so.time_sync_interval = 20ms;
  Rig rig(o, so);
  ASSERT_TRUE(rig.source->start(rig.collected.callback()));
  ASSERT_TRUE(wait_for([&] { return rig.source->round_trip_us() > 0; }));
  std::this_thread::sleep_for(60ms);
  const std::int64_t truth = rig.emulator->hub_time_us() - stage::monotonic_now_ns() / 1000;
  const std::int64_t estimate = rig.source->clock_offset_us();
  // Within half the round trip of the exchange that produced it (plus the drift since then);
  // a loaded 2-core VM can make that tens of ms, so the bound is the measured round trip.
  const double bound = std::max(5000.0, static_cast<double>(rig.source->round_trip_us()) + 2000.0);
  EXPECT_NEAR(static_cast<double>(estimate), static_cast<double>(truth), bound);
  // Real-time pacing: frames at ~120 Hz of hub time.
  ASSERT_TRUE(wait_for([&] { return rig.collected.size() >= 10; }));
  rig.source->stop();
  const auto& f = rig.collected.frames;
  EXPECT_EQ(f[9]->device_time_us - f[0]->device_time_us, 75000);
}

}  // namespace
}  // namespace toonstage::sim
