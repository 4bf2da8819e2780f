// The camera contract, run against every camera backend that runs on this machine: the sim
// camera, and the V4L2 backend over the user-space V4L2 device emulation (no /dev/video here).
// The Aravis backend's run of the same checks needs the fake GigE camera process: see
// aravis_camera_test.cpp (label network).
#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <mutex>
#include <thread>

#include "drivers/cameras/camera_device.hpp"
#include "sim/cameras/sim_camera.hpp"
#ifdef TOONSTAGE_HAVE_V4L2
#include "drivers/cameras/v4l2/v4l2_camera.hpp"
#include "sim/v4l2/fake_v4l2.hpp"
#endif

namespace toonstage::drivers {
namespace {

using namespace std::chrono_literals;

struct Frames {
  std::mutex mutex;
  std::vector<std::shared_ptr<const stage::CameraFrame>> got;
  CameraCallback callback() {
    return [this](std::shared_ptr<const stage::CameraFrame> f) {
      std::lock_guard lock(mutex);
      got.push_back(std::move(f));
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
    std::this_thread::sleep_for(5ms);
  }
  return pred();
}

CameraSettings small_settings() {
  CameraSettings s;
  s.width = 320;
  s.height = 240;
  s.fps = 60;
  s.format = stage::PixelFormat::kBgr8;
  return s;
}

struct Backend {
  std::string name;
  std::function<std::unique_ptr<CameraDevice>()> make;
};

std::vector<Backend> backends() {
  std::vector<Backend> v;
  v.push_back({"sim", [] {
                 sim::SimCameraOptions o;
                 o.id = "contract";
                 return std::make_unique<sim::SimCamera>(o);
               }});
#ifdef TOONSTAGE_HAVE_V4L2
  v.push_back({"v4l2_fake_device", [] {
                 auto dev = std::make_shared<sim::FakeV4l2Device>(sim::FakeV4l2Options{});
                 V4l2Options o;
                 o.id = "contract";
                 o.device = "/dev/video0";
                 return std::make_unique<V4l2Camera>(o, dev);
               }});
#endif
  return v;
}

class CameraContract : public ::testing::TestWithParam<Backend> {};

TEST_P(CameraContract, StreamsFramesInOrderWithBothTimestamps) {
  auto cam = GetParam().make();
  ASSERT_TRUE(cam->open());
  ASSERT_TRUE(cam->configure(small_settings()));
  Frames frames;
  ASSERT_TRUE(cam->start(frames.callback())) << cam->health().last_error;
  EXPECT_EQ(cam->health().state, DeviceState::kStreaming);
  ASSERT_TRUE(wait_for([&] { return frames.size() >= 8; })) << cam->health().last_error;
  cam->stop();
  for (std::size_t i = 0; i < frames.got.size(); ++i) {
    const auto& f = *frames.got[i];
    EXPECT_EQ(f.camera, "contract");
    EXPECT_EQ(f.image.cols, 320);
    EXPECT_EQ(f.image.rows, 240);
    EXPECT_EQ(f.image.type(), CV_8UC3);
    EXPECT_GT(f.device_time_ns, 0);
    EXPECT_GE(f.host_receipt_ns, f.device_time_ns)
        << "monotonic device clocks: receipt after capture";
    if (i > 0) {
      EXPECT_EQ(f.sequence, frames.got[i - 1]->sequence + 1);
      EXPECT_GT(f.device_time_ns, frames.got[i - 1]->device_time_ns);
    }
  }
  // The frame carries the pattern's own sequence stamp: the pixels are this frame's.
  EXPECT_EQ(sim::read_pattern_sequence(frames.got.back()->image), frames.got.back()->sequence);
}

TEST_P(CameraContract, NoCallbackAfterStopAndHealthMatchesDeliveries) {
  auto cam = GetParam().make();
  ASSERT_TRUE(cam->configure(small_settings()));
  Frames frames;
  ASSERT_TRUE(cam->start(frames.callback()));
  ASSERT_TRUE(wait_for([&] { return frames.size() >= 3; }));
  cam->stop();
  const std::size_t n = frames.size();
  std::this_thread::sleep_for(60ms);
  EXPECT_EQ(frames.size(), n);
  const auto h = cam->health();
  EXPECT_EQ(h.frames, n);
  EXPECT_EQ(h.drops, 0u);
  EXPECT_EQ(h.state, DeviceState::kOpen);
  cam->close();
  EXPECT_EQ(cam->health().state, DeviceState::kClosed);
}

TEST_P(CameraContract, RefusesToReconfigureWhileStreamingAndRestarts) {
  auto cam = GetParam().make();
  ASSERT_TRUE(cam->configure(small_settings()));
  Frames frames;
  ASSERT_TRUE(cam->start(frames.callback()));
  EXPECT_EQ(cam->configure(small_settings()).code(), Status::Code::kBusy);
  EXPECT_EQ(cam->start(frames.callback()).code(), Status::Code::kBusy);
  cam->stop();
  cam->stop();  // idempotent
  Frames again;
  ASSERT_TRUE(cam->start(again.callback())) << cam->health().last_error;
  ASSERT_TRUE(wait_for([&] { return again.size() >= 2; }));
  cam->close();
}

INSTANTIATE_TEST_SUITE_P(Backends, CameraContract, ::testing::ValuesIn(backends()),
                         [](const auto& info) { return info.param.name; });

TEST(SimCamera, DropsAndDelaysAsConfigured) {
  sim::SimCameraOptions o;
  o.settings = small_settings();
  o.drop = {3, 4, 9};
  o.delay = 30ms;
  o.max_frames = 15;
  sim::SimCamera cam(o);
  Frames frames;
  ASSERT_TRUE(cam.start(frames.callback()));
  ASSERT_TRUE(wait_for([&] { return frames.size() == 12; }));
  cam.stop();
  EXPECT_EQ(cam.health().drops, 3u);
  std::vector<std::uint64_t> seqs;
  for (const auto& f : frames.got) {
    seqs.push_back(f->sequence);
    EXPECT_GE(f->host_receipt_ns - f->device_time_ns, 30'000'000) << "delivered after the delay";
  }
  EXPECT_EQ(seqs, (std::vector<std::uint64_t>{0, 1, 2, 5, 6, 7, 8, 10, 11, 12, 13, 14}));
}

TEST(SimCamera, HardwareTriggerExposesOneFramePerEdge) {
  sim::SimCameraOptions o;
  o.settings = small_settings();
  o.settings.trigger = CameraTrigger::kHardware;
  sim::SimCamera cam(o);
  Frames frames;
  ASSERT_TRUE(cam.start(frames.callback()));
  const stage::Nanos t0 = stage::monotonic_now_ns();
  for (std::uint64_t c = 0; c < 5; ++c) {
    cam.hardware_trigger(c, t0 + static_cast<stage::Nanos>(c) * 1000);
    ASSERT_TRUE(wait_for([&] { return frames.size() == c + 1; }));
  }
  std::this_thread::sleep_for(50ms);
  ASSERT_EQ(frames.size(), 5u) << "free-running frames in hardware-trigger mode";
  for (std::uint64_t c = 0; c < 5; ++c) {
    EXPECT_EQ(frames.got[c]->trigger_count, c);
    EXPECT_EQ(frames.got[c]->device_time_ns, t0 + static_cast<stage::Nanos>(c) * 1000);
  }
  // Edges faster than the camera exposes: at most two wait, the rest are missed and counted
  // (nothing piles up to be rendered after the fact).
  for (std::uint64_t c = 5; c < 25; ++c) cam.hardware_trigger(c, t0);
  std::this_thread::sleep_for(200ms);
  cam.stop();
  const auto h = cam.health();
  const std::uint64_t missed =
      h.counters.count("missed_triggers") ? h.counters.at("missed_triggers") : 0;
  EXPECT_EQ(frames.size() - 5 + missed, 20u);
  EXPECT_GT(missed, 0u);
  EXPECT_EQ(cam.software_trigger().code(), Status::Code::kInvalidArgument);
}

#ifdef TOONSTAGE_HAVE_V4L2
TEST(V4l2Camera, NegotiatesEachFormatAndDecodes) {
  for (auto [format, fourcc] : {std::pair{stage::PixelFormat::kYuyv, "YUYV"},
                                {stage::PixelFormat::kMjpeg, "MJPG"},
                                {stage::PixelFormat::kGray8, "GREY"}}) {
    auto dev = std::make_shared<sim::FakeV4l2Device>(sim::FakeV4l2Options{});
    V4l2Options o;
    o.settings = small_settings();
    o.settings.format = format;
    V4l2Camera cam(o, dev);
    Frames frames;
    ASSERT_TRUE(cam.start(frames.callback())) << cam.health().last_error;
    ASSERT_TRUE(wait_for([&] { return frames.size() >= 3; })) << cam.health().last_error;
    cam.stop();
    EXPECT_EQ(cam.info().details.at("fourcc"), fourcc);
    EXPECT_EQ(cam.info().model, "toonstage fake V4L2 camera");
    const auto& img = frames.got.back()->image;
    EXPECT_EQ(img.type(), format == stage::PixelFormat::kGray8 ? CV_8UC1 : CV_8UC3);
    EXPECT_EQ(sim::read_pattern_sequence(img), frames.got.back()->sequence) << fourcc;
    cam.close();
    EXPECT_EQ(dev->open_handles(), 0) << "closed its fd";
    EXPECT_EQ(dev->mapped_buffers(), 0) << "unmapped its buffers";
  }
}

TEST(V4l2Camera, ExplainsAFormatTheDeviceDoesNotOffer) {
  sim::FakeV4l2Options fo;
  fo.formats = {V4L2_PIX_FMT_YUYV};
  auto dev = std::make_shared<sim::FakeV4l2Device>(fo);
  V4l2Options o;
  o.settings.format = stage::PixelFormat::kMjpeg;
  V4l2Camera cam(o, dev);
  const Status s = cam.open();
  EXPECT_EQ(s.code(), Status::Code::kUnsupported);
  EXPECT_NE(s.message().find("device offers: YUYV"), std::string::npos) << s.message();
  V4l2Options missing;
  missing.device = "/dev/video7";
  V4l2Camera absent(missing, dev);
  EXPECT_EQ(absent.open().code(), Status::Code::kNotFound);
}

TEST(V4l2Camera, CountsDriverDropsAndCorruptFramesExactly) {
  sim::FakeV4l2Options fo;
  fo.skip_sequence = {4, 5, 11};
  fo.error_sequence = {8};
  auto dev = std::make_shared<sim::FakeV4l2Device>(fo);
  V4l2Options o;
  o.settings = small_settings();
  V4l2Camera cam(o, dev);
  Frames frames;
  ASSERT_TRUE(cam.start(frames.callback()));
  ASSERT_TRUE(wait_for([&] { return frames.size() >= 14; }));
  cam.stop();
  const auto h = cam.health();
  // The injected skips, plus any frame that fell due while every buffer was still with us (a
  // loaded machine): the device says how many.
  EXPECT_EQ(h.drops, 3u + dev->lost_no_buffer());
  EXPECT_EQ(h.counters.at("corrupt_frames"), 1u);
  for (const auto& f : frames.got) EXPECT_NE(f->sequence, 8u) << "a corrupt frame is not delivered";
}

TEST(V4l2Camera, TreatsEnodevAsUnplugAndReconnects) {
  sim::FakeV4l2Options fo;
  fo.unplug_after = 6;
  auto dev = std::make_shared<sim::FakeV4l2Device>(fo);
  V4l2Options o;
  o.settings = small_settings();
  o.backoff.initial = 20ms;
  o.backoff.max = 50ms;
  V4l2Camera cam(o, dev);
  Frames frames;
  ASSERT_TRUE(cam.start(frames.callback()));
  ASSERT_TRUE(wait_for([&] { return cam.health().state == DeviceState::kReconnecting; }));
  EXPECT_NE(cam.health().last_error.find("device gone"), std::string::npos)
      << cam.health().last_error;
  const std::size_t before = frames.size();
  dev->replug();
  ASSERT_TRUE(wait_for([&] { return cam.health().reconnects == 1 && frames.size() >= before + 3; }))
      << cam.health().last_error;
  EXPECT_EQ(cam.health().state, DeviceState::kStreaming);
  cam.close();
  EXPECT_EQ(dev->open_handles(), 0);
}
#endif

}  // namespace
}  // namespace toonstage::drivers
