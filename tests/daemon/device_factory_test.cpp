// The host's device factory: every backend name builds (the real ones through drivers/factory,
// the simulated ones through sim/stage), the sim stage's default devices run on the performer
// model, unknown names and absent hardware are clear errors.
#include "firmware-host/daemon/device_factory.hpp"

#include "core/motion/marker_set.hpp"
#include "drivers/factory/device_factory.hpp"
#include "sim/stage/sim_devices.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <mutex>
#include <thread>

namespace toonstage::host {
namespace {

using namespace std::chrono_literals;

template <typename Pred>
bool wait_for(Pred pred, std::chrono::milliseconds limit = 10s) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return pred();
}

TEST(DeviceFactory, TheEmulatedHubStreamsThePerformersVirtualMarkers) {
  MarkerSourceSpec spec;
  spec.performer_seconds = 4;
  std::unique_ptr<drivers::MarkerSource> src;
  ASSERT_TRUE(make_marker_source(spec, &src));
  std::mutex m;
  std::vector<std::shared_ptr<const stage::MarkerFrame>> got;
  ASSERT_TRUE(src->start([&](auto f) {
    std::lock_guard lock(m);
    got.push_back(std::move(f));
  })) << src->health().last_error;
  ASSERT_TRUE(wait_for([&] {
    std::lock_guard lock(m);
    return got.size() >= 5;
  }));
  src->stop();
  const auto labels = motion::cmu31_marker_set().labels();
  std::lock_guard lock(m);
  EXPECT_EQ(got.back()->markers.size(), labels.size());
  // A standing/walking performer: markers between the floor and 2.5 m.
  for (const auto& mk : got.back()->markers) {
    EXPECT_GT(mk.position.y(), -0.1f);
    EXPECT_LT(mk.position.y(), 2.5f);
  }
  EXPECT_EQ(src->info().backend, "hub-emulator");
}

// markers.loop: false on the emulator: one performer clip, then the stream ends (it used to wrap).
TEST(DeviceFactory, TheEmulatorWithoutLoopStopsAfterOneClip) {
  for (const bool loop : {false, true}) {
    MarkerSourceSpec spec;
    spec.performer_seconds = 1.0;
    spec.settings.rate_hz = 120;
    spec.loop = loop;
    spec.realtime = false;  // as fast as the host reads: the clip's 120 frames at once
    std::unique_ptr<drivers::MarkerSource> src;
    ASSERT_TRUE(make_marker_source(spec, &src));
    std::mutex m;
    std::uint64_t frames = 0;
    ASSERT_TRUE(src->start([&](auto) {
      std::lock_guard lock(m);
      ++frames;
    })) << src->health().last_error;
    ASSERT_TRUE(wait_for([&] {
      std::lock_guard lock(m);
      return frames >= 120;
    }));
    std::this_thread::sleep_for(500ms);
    src->stop();
    std::lock_guard lock(m);
    if (loop) {
      EXPECT_GT(frames, 120u) << "a looping emulator keeps streaming";
    } else {
      EXPECT_EQ(frames, 120u) << "one second of clip at 120 Hz";
    }
  }
}

TEST(DeviceFactory, TheSimCameraRendersThePerformer) {
  CameraSpec spec;
  spec.settings.width = 160;
  spec.settings.height = 120;
  spec.settings.fps = 20;
  std::unique_ptr<drivers::CameraDevice> cam;
  ASSERT_TRUE(make_camera(spec, &cam));
  std::mutex m;
  std::shared_ptr<const stage::CameraFrame> last;
  ASSERT_TRUE(cam->start([&](auto f) {
    std::lock_guard lock(m);
    last = std::move(f);
  }));
  const bool got = wait_for([&] {
    std::lock_guard lock(m);
    return last != nullptr || cam->health().state == drivers::DeviceState::kFailed;
  });
  cam->stop();
  if (cam->health().state == drivers::DeviceState::kFailed)
    GTEST_SKIP() << "no headless GL here: " << cam->health().last_error;
  ASSERT_TRUE(got);
  std::lock_guard lock(m);
  ASSERT_EQ(last->image.cols, 160);
  ASSERT_EQ(last->image.type(), CV_8UC3);
  // The figure covers some pixels and not all: it is in view, not the whole frame.
  cv::Mat grey, fg;
  cv::cvtColor(last->image, grey, cv::COLOR_BGR2GRAY);
  const cv::Scalar bg = last->image.at<cv::Vec3b>(0, 0);
  cv::Mat diff;
  cv::absdiff(last->image, bg, diff);
  cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
  const int figure = cv::countNonZero(diff > 20);
  EXPECT_GT(figure, 100);
  EXPECT_LT(figure, 160 * 120 / 2);
}

TEST(DeviceFactory, UnknownBackendsAndAbsentHardwareAreClearErrors) {
  MarkerSourceSpec ms;
  ms.backend = "telepathy";
  std::unique_ptr<drivers::MarkerSource> src;
  EXPECT_EQ(make_marker_source(ms, &src).code(), Status::Code::kInvalidArgument);
  ms.backend = "usb-hub";
  ms.device = "12:34:56";
  EXPECT_EQ(make_marker_source(ms, &src).code(), Status::Code::kInvalidArgument);
  CameraSpec cs;
  cs.backend = "webcam";
  std::unique_ptr<drivers::CameraDevice> cam;
  EXPECT_NE(make_camera(cs, &cam).message().find("v4l2, aravis, sim"), std::string::npos);
  cs.backend = "v4l2";
  cs.device = "/dev/video-none";
  ASSERT_TRUE(make_camera(cs, &cam));
  EXPECT_EQ(cam->open().code(), Status::Code::kNotFound);
  SyncSpec ss;
  ss.backend = "gpiod";
  std::unique_ptr<drivers::SyncLine> line;
  if (make_sync_line(ss, &line)) {
    EXPECT_FALSE(line->open());  // no GPIO chip on this machine
  }
  for (const auto& b : backends()) EXPECT_FALSE(b.name.empty());
}

// Each backend comes from the layer it belongs to: the real ones from drivers/ (never marked
// simulated), the simulated ones from sim/, and the host's list is exactly the two together.
TEST(DeviceFactory, RealBackendsComeFromDriversAndSimulatedOnesFromSim) {
  std::vector<std::string> want;
  for (const auto& b : drivers::backends()) {
    EXPECT_FALSE(b.simulated) << b.name;
    want.push_back(b.device_class + "/" + b.name);
  }
  for (const auto& b : sim::backends()) {
    EXPECT_TRUE(b.simulated) << b.name;
    EXPECT_TRUE(b.compiled_in) << b.name;
    EXPECT_FALSE(drivers::is_backend(b.device_class, b.name)) << b.name;
    want.push_back(b.device_class + "/" + b.name);
  }
  std::vector<std::string> got;
  for (const auto& b : backends()) got.push_back(b.device_class + "/" + b.name);
  std::sort(want.begin(), want.end());
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got, want);
  // drivers/ alone knows no simulated name, and names its own in the error.
  drivers::MarkerSourceSpec ms;
  ms.backend = "hub-emulator";
  std::unique_ptr<drivers::MarkerSource> src;
  const Status s = drivers::make_marker_source(ms, &src);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("usb-hub, c3d-playback, bvh-playback"), std::string::npos)
      << s.message();
  drivers::CameraSpec cs;
  cs.backend = "sim";
  std::unique_ptr<drivers::CameraDevice> cam;
  EXPECT_EQ(drivers::make_camera(cs, &cam).code(), Status::Code::kInvalidArgument);
}

}  // namespace
}  // namespace toonstage::host
