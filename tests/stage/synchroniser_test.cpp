// Clock fitting and stage-frame assembly on plain data: known clocks, known delays, known
// faults.
#include "core/stage/synchroniser.hpp"

#include <gtest/gtest.h>

#include <random>

namespace toonstage::stage {
namespace {

constexpr Nanos kMs = 1'000'000;

TEST(ClockFit, RecoversOffsetAndDriftUnderDelayJitter) {
  ClockFit fit(512);
  std::mt19937 rng(3);
  std::exponential_distribution<double> delay(1.0 / 2e6);  // mean 2 ms transport delay
  const double drift = 150e-6;
  const Nanos offset = 7'000'000'000;
  Nanos host = 0;
  for (int i = 0; i < 1200; ++i) {  // 10 s at 120 Hz
    const Nanos device = static_cast<Nanos>(i) * 8'333'333;
    host = offset + static_cast<Nanos>(static_cast<double>(device) * (1.0 + drift));
    fit.add(device, host + 200'000 + static_cast<Nanos>(delay(rng)));
  }
  ASSERT_TRUE(fit.ready());
  EXPECT_NEAR(fit.drift_ppm(), 150.0, 15.0);
  // The lower envelope sits at the minimum delay (0.2 ms), not at the mean (2.2 ms).
  const Nanos device = 1199LL * 8'333'333;
  const Nanos truth = offset + static_cast<Nanos>(static_cast<double>(device) * (1.0 + drift));
  EXPECT_NEAR(static_cast<double>(fit.to_host(device) - truth), 200'000.0, 150'000.0);
  EXPECT_GT(fit.median_delay_ns(), 0.5e6);
}

TEST(ClockFit, RestartsWhenTheDeviceClockSteps) {
  ClockFit fit;
  for (int i = 0; i < 100; ++i) fit.add(5'000'000'000 + i * 10 * kMs, 1'000 * kMs + i * 10 * kMs);
  EXPECT_EQ(fit.restarts(), 0u);
  fit.add(0, 2'000 * kMs);  // replugged: the device counts from zero again
  EXPECT_EQ(fit.restarts(), 1u);
  EXPECT_EQ(fit.samples(), 1u);
  EXPECT_EQ(fit.to_host(10 * kMs), 2'010 * kMs);
}

// A synthetic stage: markers at 120 Hz (hub clock: +3 s, +100 ppm), two cameras at 30 Hz
// (their own clocks), every camera frame exposed on every 4th marker frame.
struct Stage {
  Synchroniser sync;
  std::mt19937 rng{11};
  explicit Stage(SynchroniserOptions o = make_options()) : sync(std::move(o)) {}
  static SynchroniserOptions make_options() {
    SynchroniserOptions o;
    o.cameras = {"camA", "camB"};
    o.match_tolerance_ns = 4 * kMs;
    o.max_wait_ns = 80 * kMs;
    o.marker_clock.latency_ns = 1 * kMs;  // the fixed part of each device's delay
    o.camera_clocks = {{false, 12 * kMs}, {false, 12 * kMs}};
    return o;
  }
  static Nanos true_time(int k) { return 10'000 * kMs + static_cast<Nanos>(k) * 8'333'333; }
  std::shared_ptr<MarkerFrame> marker(int k, bool trigger = false) {
    auto f = std::make_shared<MarkerFrame>();
    f->source = "hub0";
    f->sequence = static_cast<std::uint64_t>(k);
    const Nanos t = true_time(k);
    f->device_time_us =
        (3'000'000'000'000LL + static_cast<Nanos>(static_cast<double>(t) * 1.0001)) / 1000;
    f->host_receipt_ns = t + 1 * kMs + static_cast<Nanos>(rng() % 1000) * 1000;
    if (trigger) f->trigger_count = static_cast<std::uint64_t>(k / 4);
    return f;
  }
  std::shared_ptr<CameraFrame> camera(const std::string& name, int k, bool trigger = false) {
    auto f = std::make_shared<CameraFrame>();
    f->camera = name;
    f->sequence = static_cast<std::uint64_t>(k / 4);
    const Nanos t = true_time(k);
    f->device_time_ns = (name == "camA" ? 1'000 * kMs : -5'000 * kMs) + t;
    f->host_receipt_ns = t + 12 * kMs + static_cast<Nanos>(rng() % 3000) * 1000;
    if (trigger) f->trigger_count = static_cast<std::uint64_t>(k / 4);
    return f;
  }
};

TEST(Synchroniser, MatchesCamerasToTheirMarkerFrameByTime) {
  Stage s;
  std::vector<StageFrame> out;
  for (int k = 0; k < 480; ++k) {
    s.sync.push_markers(s.marker(k));
    if (k % 4 == 0) {
      s.sync.push_camera(s.camera("camA", k));
      s.sync.push_camera(s.camera("camB", k));
    }
    auto got = s.sync.poll(Stage::true_time(k) + 15 * kMs);
    out.insert(out.end(), got.begin(), got.end());
  }
  auto rest = s.sync.flush(Stage::true_time(480));
  out.insert(out.end(), rest.begin(), rest.end());
  ASSERT_EQ(out.size(), 480u);
  int with_cameras = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].index, i);
    EXPECT_EQ(out[i].markers->sequence, i);
    ASSERT_EQ(out[i].cameras.size(), 2u);
    if (i < 40) continue;  // the clocks settle over the first few frames
    const bool expect = i % 4 == 0;
    EXPECT_EQ(out[i].cameras[0] != nullptr, expect) << i;
    EXPECT_EQ(out[i].cameras[1] != nullptr, expect) << i;
    if (out[i].cameras[0]) {
      EXPECT_EQ(out[i].cameras[0]->sequence, i / 4);
      ++with_cameras;
    }
  }
  EXPECT_EQ(with_cameras, 110);
  // The hub clock runs 100 ppm fast, so host = device / 1.0001.
  EXPECT_NEAR(s.sync.marker_clock().drift_ppm(), -100.0, 20.0);
  const auto& st = s.sync.stats();
  EXPECT_EQ(st.marker_drops + st.marker_duplicates + st.marker_late + st.overflow, 0u);
}

TEST(Synchroniser, MatchesByTriggerCounterWhenBothCarryOne) {
  Stage s;
  std::vector<StageFrame> out;
  for (int k = 0; k < 80; ++k) {
    s.sync.push_markers(s.marker(k, k % 4 == 0));
    // Trigger-counted frames match even with a wildly wrong camera clock.
    if (k % 4 == 0) {
      auto c = s.camera("camA", k, true);
      c->device_time_ns += 1'000'000 * kMs * (k % 8 ? 1 : -1);
      s.sync.push_camera(c);
    }
    auto got = s.sync.poll(Stage::true_time(k) + 100 * kMs);
    out.insert(out.end(), got.begin(), got.end());
  }
  auto rest = s.sync.flush(0);
  out.insert(out.end(), rest.begin(), rest.end());
  ASSERT_EQ(out.size(), 80u);
  for (std::size_t i = 0; i < out.size(); i += 4) {
    ASSERT_TRUE(out[i].cameras[0]) << i;
    EXPECT_EQ(*out[i].cameras[0]->trigger_count, *out[i].markers->trigger_count);
  }
  EXPECT_EQ(s.sync.stats().cameras[0].matched_by_trigger, 20u);
}

TEST(Synchroniser, CountsDropsDuplicatesAndLateFrames) {
  Stage s;
  std::vector<StageFrame> out;
  auto poll = [&](Nanos now) {
    auto got = s.sync.poll(now);
    out.insert(out.end(), got.begin(), got.end());
  };
  for (int k = 0; k < 10; ++k) s.sync.push_markers(s.marker(k));
  s.sync.push_markers(s.marker(5));        // duplicate of a pending frame
  s.sync.push_markers(s.marker(13));       // 10, 11, 12 dropped
  poll(Stage::true_time(13) + 200 * kMs);  // everything waited long enough
  EXPECT_EQ(out.size(), 11u);
  s.sync.push_markers(s.marker(12));         // arrives after 13 went out: late
  s.sync.push_markers(s.marker(13));         // again: late/duplicate of an emitted one
  s.sync.push_camera(s.camera("camA", 0));   // its marker frame is long gone
  s.sync.push_camera(s.camera("camA", 4));   // camera sequence 0 -> 1 fine
  s.sync.push_camera(s.camera("camA", 4));   // duplicate camera frame
  s.sync.push_camera(s.camera("camA", 16));  // camera sequence 1 -> 4: 2 dropped
  s.sync.push_camera(s.camera("nobody", 0));
  const auto& st = s.sync.stats();
  EXPECT_EQ(st.marker_duplicates, 1u);
  EXPECT_EQ(st.marker_drops, 3u);
  EXPECT_EQ(st.marker_late, 2u);
  EXPECT_EQ(st.cameras[0].duplicates, 1u);
  EXPECT_EQ(st.cameras[0].drops, 2u);
  EXPECT_EQ(st.cameras[0].late, 2u);
  EXPECT_EQ(st.unknown_camera, 1u);
}

// A replugged hub starts its frame counter again from 0: the new stream is taken as a new
// stream (pending frames first), not as thousands of late frames.
TEST(Synchroniser, AFrameCounterThatStartsOverIsANewStream) {
  SynchroniserOptions o;  // markers only: the pose path's synchroniser
  Synchroniser sync(o);
  std::vector<std::uint64_t> emitted;
  auto frame = [](std::uint64_t seq, Nanos t) {
    auto f = std::make_shared<MarkerFrame>();
    f->sequence = seq;
    f->device_time_us = t / 1000;
    f->host_receipt_ns = t + kMs;
    return f;
  };
  Nanos t = 1'000 * kMs;
  for (std::uint64_t k = 0; k < 500; ++k, t += 8 * kMs) {
    sync.push_markers(frame(k, t));
    for (const auto& sf : sync.poll(t + kMs)) emitted.push_back(sf.markers->sequence);
  }
  t += 1'000 * kMs;  // unplugged for a second
  for (std::uint64_t k = 0; k < 100; ++k, t += 8 * kMs) {
    sync.push_markers(frame(k, t));
    for (const auto& sf : sync.poll(t + kMs)) emitted.push_back(sf.markers->sequence);
  }
  ASSERT_EQ(emitted.size(), 600u);
  EXPECT_EQ(emitted[499], 499u);
  EXPECT_EQ(emitted[500], 0u);
  EXPECT_EQ(emitted.back(), 99u);
  EXPECT_EQ(sync.stats().marker_restarts, 1u);
  EXPECT_EQ(sync.stats().marker_late, 0u);
  // A frame a few behind the newest is still a reordered frame, not a restart.
  sync.push_markers(frame(90, t));
  EXPECT_EQ(sync.stats().marker_late, 1u);
  EXPECT_EQ(sync.stats().marker_restarts, 1u);
}

TEST(Synchroniser, HoldsBoundedStateWhenCamerasNeverCome) {
  auto o = Stage::make_options();
  o.max_pending = 32;
  o.max_camera_buffer = 4;
  Stage s(o);
  std::size_t emitted = 0;
  for (int k = 0; k < 1000; ++k) {
    s.sync.push_markers(s.marker(k));
    // The clock never advances past max_wait: only the bound releases frames.
    emitted += s.sync.poll(Stage::true_time(0)).size();
    ASSERT_LE(s.sync.pending(), 33u);
  }
  EXPECT_EQ(emitted, 1000u - s.sync.pending());
  EXPECT_EQ(s.sync.stats().overflow, emitted);
  // Camera frames matching nothing are bounded too.
  for (int k = 0; k < 100; ++k) {
    auto c = s.camera("camB", 4 * k);
    c->host_receipt_ns += 1'000'000 * kMs;  // arrives (and so maps) far in the future
    s.sync.push_camera(c);
  }
  EXPECT_GE(s.sync.stats().cameras[1].unmatched, 90u);
}

TEST(Synchroniser, CamerasArrivingBeforeTheirMarkerFrameStillMatch) {
  Stage s;
  std::vector<StageFrame> out;
  for (int k = 0; k < 200; ++k) {
    if (k % 4 == 0) s.sync.push_camera(s.camera("camA", k));
    if (k % 4 == 0) s.sync.push_camera(s.camera("camB", k));
    s.sync.push_markers(s.marker(k));
    auto got = s.sync.poll(Stage::true_time(k) + 5 * kMs);
    out.insert(out.end(), got.begin(), got.end());
  }
  int matched = 0;
  for (const auto& f : out) matched += f.cameras[0] != nullptr && f.index > 40;
  EXPECT_GE(matched, 35);
}

}  // namespace
}  // namespace toonstage::stage
