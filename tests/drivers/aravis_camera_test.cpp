// The Aravis backend end to end against Aravis's fake GigE Vision camera
// (arv-fake-gv-camera-0.8, package aravis-tools): real GVCP/GVSP over loopback, packet loss,
// several cameras at once, losing and regaining a camera.
#include "drivers/cameras/aravis/aravis_camera.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <thread>

extern char** environ;

namespace toonstage::drivers {
namespace {

using namespace std::chrono_literals;
constexpr const char* kFakeCamera = "/usr/bin/arv-fake-gv-camera-0.8";

// One fake camera process; killed when the object dies.
class FakeCamera {
 public:
  FakeCamera(const std::string& address, const std::string& serial, int lost_per_thousand = 0) {
    std::vector<std::string> args = {kFakeCamera, "-i", address, "-s", serial};
    if (lost_per_thousand > 0) {
      args.push_back("-r");
      args.push_back(std::to_string(lost_per_thousand));
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, kFakeCamera, nullptr, nullptr, argv.data(), environ) != 0) pid_ = -1;
    std::this_thread::sleep_for(300ms);  // let it bind its GVCP socket
  }
  ~FakeCamera() { kill(); }
  void kill() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int st = 0;
      ::waitpid(pid_, &st, 0);
    }
    pid_ = -1;
  }
  bool running() const { return pid_ > 0; }

 private:
  pid_t pid_ = -1;
};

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
bool wait_for(Pred pred, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return pred();
}

AravisOptions options_for(const std::string& address) {
  AravisOptions o;
  o.id = "gige-" + address;
  o.device = address;
  o.settings.width = 512;
  o.settings.height = 512;
  o.settings.fps = 25;
  o.settings.format = stage::PixelFormat::kGray8;
  o.stall_timeout = 1500ms;
  o.backoff.initial = 100ms;
  o.backoff.max = 400ms;
  return o;
}

class AravisFake : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kFakeCamera))
      GTEST_SKIP() << kFakeCamera << " not installed (Debian package aravis-tools)";
  }
};

TEST_F(AravisFake, OpensConfiguresAndStreamsFromTheFakeCamera) {
  FakeCamera fake("127.0.0.1", "TS0001");
  ASSERT_TRUE(fake.running());
  AravisCamera cam(options_for("127.0.0.1"));
  ASSERT_TRUE(cam.open()) << cam.health().last_error;
  const auto info = cam.info();
  EXPECT_EQ(info.serial, "TS0001");
  EXPECT_NE(info.model.find("Fake"), std::string::npos) << info.model;
  EXPECT_EQ(info.details.at("protocol"), "GigE Vision");
  Frames frames;
  ASSERT_TRUE(cam.start(frames.callback())) << cam.health().last_error;
  ASSERT_TRUE(wait_for([&] { return frames.size() >= 10; }, 5s)) << cam.health().last_error;
  cam.stop();
  const std::size_t n = frames.size();
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(frames.size(), n) << "no callback after stop()";
  for (std::size_t i = 1; i < n; ++i) {
    EXPECT_GT(frames.got[i]->sequence, frames.got[i - 1]->sequence);
    EXPECT_GT(frames.got[i]->device_time_ns, frames.got[i - 1]->device_time_ns);
    EXPECT_GE(frames.got[i]->host_receipt_ns, frames.got[i - 1]->host_receipt_ns);
  }
  const auto& img = frames.got.back()->image;
  EXPECT_EQ(img.cols, 512);
  EXPECT_EQ(img.rows, 512);
  EXPECT_EQ(img.type(), CV_8UC1);
  const auto h = cam.health();
  EXPECT_EQ(h.state, DeviceState::kOpen);
  EXPECT_EQ(h.frames, n);
  EXPECT_EQ(h.counters.at("lost_packets"), 0u);
}

TEST_F(AravisFake, CountsLostPacketsAndMissingFrames) {
  FakeCamera fake("127.0.0.1", "TS0002", 3);  // 0.3 % of GVSP packets never sent
  auto o = options_for("127.0.0.1");
  o.packet_resend = false;  // let the loss show as incomplete frames
  AravisCamera cam(o);
  Frames frames;
  ASSERT_TRUE(cam.start(frames.callback())) << cam.health().last_error;
  ASSERT_TRUE(wait_for(
      [&] {
        const auto h = cam.health();
        return h.counters.count("lost_packets") && h.counters.at("lost_packets") > 0 &&
               h.drops > 0 && frames.size() >= 2;
      },
      8s))
      << [&] {
           std::string t = "frames " + std::to_string(frames.size()) + " drops " +
                           std::to_string(cam.health().drops);
           for (const auto& [k, v] : cam.health().counters) t += " " + k + "=" + std::to_string(v);
           return t;
         }();
  cam.stop();
  const auto h = cam.health();
  EXPECT_GT(h.counters.at("incomplete_frames"), 0u);
  EXPECT_EQ(h.drops, h.counters.at("incomplete_frames")) << "each incomplete frame is one drop";
  EXPECT_EQ(cam.health().state, DeviceState::kOpen);
}

TEST_F(AravisFake, StreamsFromTwoCamerasAtOnce) {
  // A second loopback address for the second camera (GVCP's port is fixed).
  bool added = false;
  if (std::system("ip addr show dev lo | grep -q 'inet 127.0.0.2/'") != 0) {
    if (std::system("ip addr add 127.0.0.2/8 dev lo 2>/dev/null") != 0)
      GTEST_SKIP()
          << "cannot add 127.0.0.2 to lo (needs root): two fake cameras need two addresses";
    added = true;
  }
  struct Cleanup {
    bool added;
    ~Cleanup() {
      if (added && std::system("ip addr del 127.0.0.2/8 dev lo") != 0) {
      }
    }
  } cleanup{added};
  FakeCamera a("127.0.0.1", "TSA"), b("127.0.0.2", "TSB");
  AravisCamera ca(options_for("127.0.0.1")), cb(options_for("127.0.0.2"));
  Frames fa, fb;
  ASSERT_TRUE(ca.start(fa.callback())) << ca.health().last_error;
  ASSERT_TRUE(cb.start(fb.callback())) << cb.health().last_error;
  ASSERT_TRUE(wait_for([&] { return fa.size() >= 8 && fb.size() >= 8; }, 8s));
  ca.stop();
  cb.stop();
  EXPECT_EQ(ca.info().serial, "TSA");
  EXPECT_EQ(cb.info().serial, "TSB");
  EXPECT_EQ(fa.got[0]->camera, "gige-127.0.0.1");
  EXPECT_EQ(fb.got[0]->camera, "gige-127.0.0.2");
}

TEST_F(AravisFake, ReconnectsWhenTheCameraComesBack) {
  auto fake = std::make_unique<FakeCamera>("127.0.0.1", "TS0003");
  AravisCamera cam(options_for("127.0.0.1"));
  Frames frames;
  ASSERT_TRUE(cam.start(frames.callback())) << cam.health().last_error;
  ASSERT_TRUE(wait_for([&] { return frames.size() >= 3; }, 5s));
  fake->kill();  // unplugged
  ASSERT_TRUE(wait_for([&] { return cam.health().state == DeviceState::kReconnecting; }, 6s));
  fake = std::make_unique<FakeCamera>("127.0.0.1", "TS0003");
  const std::size_t before = frames.size();
  ASSERT_TRUE(
      wait_for([&] { return cam.health().reconnects == 1 && frames.size() > before + 2; }, 10s))
      << cam.health().last_error;
  EXPECT_EQ(cam.health().state, DeviceState::kStreaming);
  cam.stop();
}

TEST_F(AravisFake, AbsentCameraIsAClearError) {
  auto o = options_for("127.0.0.1");
  o.device = "No-Such-Camera-42";
  AravisCamera cam(o);
  const Status s = cam.open();
  EXPECT_EQ(s.code(), Status::Code::kNotFound);
  EXPECT_NE(s.message().find("No-Such-Camera-42"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace toonstage::drivers
