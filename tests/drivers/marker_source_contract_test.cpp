// The marker source contract, run against every marker backend that runs here: the hub over
// the emulator's socketpair, the libusb transport over the emulated USB bus (no USB host
// controller on this machine), C3D playback and BVH playback (virtual markers).
#include <gtest/gtest.h>

#include <fstream>
#include <mutex>
#include <thread>

#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"
#include "drivers/markers/hub/hub_source.hpp"
#include "drivers/markers/playback/playback_source.hpp"
#include "sim/hub/hub_emulator.hpp"
#include "sim/performer/performer.hpp"
#include "tests/support/test_data.hpp"
#ifdef TOONSTAGE_HAVE_LIBUSB
#include "drivers/markers/hub/usb_transport.hpp"
#include "sim/usb/emulated_usb_bus.hpp"
#endif

namespace toonstage::drivers {
namespace {

using namespace std::chrono_literals;

struct Frames {
  std::mutex mutex;
  std::vector<std::shared_ptr<const stage::MarkerFrame>> got;
  MarkerCallback callback() {
    return [this](std::shared_ptr<const stage::MarkerFrame> f) {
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
    std::this_thread::sleep_for(2ms);
  }
  return pred();
}

sim::HubEmulatorOptions emulator_options() {
  sim::HubEmulatorOptions o;
  o.markers = sim::joint_marker_model(sim::performer_motion(2.0, 120.0));
  o.default_rate_hz = 240;
  o.serial = "EMU-CONTRACT";
  return o;
}

// Files the playback backends read, written once per test binary into the build tree.
const test::TempDir& files() {
  static test::TempDir dir("marker-contract");
  static bool written = [] {
    const auto clip = sim::performer_motion(1.0, 120.0);
    motion::write_bvh(dir.path() / "performer.bvh", clip);
    motion::C3dWriter w(dir.path() / "markers.c3d", {"A", "B", "C"}, 240.0, "mm");
    for (int t = 0; t < 60; ++t) {
      const double xyz[9] = {double(t), 0, 1000, 10, double(t), 1000, 0, 0, double(-t)};
      const std::uint8_t valid[3] = {1, std::uint8_t(t % 10 != 0), 1};
      w.append(xyz, valid);
    }
    w.finish();
    return true;
  }();
  (void)written;
  return dir;
}

struct Backend {
  std::string name;
  std::function<std::unique_ptr<MarkerSource>()> make;
};

std::vector<Backend> backends() {
  std::vector<Backend> v;
  v.push_back({"hub_emulator", [] {
                 auto emu = std::make_shared<sim::HubEmulator>(emulator_options());
                 HubSourceOptions o;
                 o.id = "contract";
                 o.settings.rate_hz = 240;
                 return std::make_unique<HubMarkerSource>(sim::make_emulator_transport(emu), o);
               }});
#ifdef TOONSTAGE_HAVE_LIBUSB
  v.push_back({"usb_hub_emulated_bus", [] {
                 auto emu = std::make_shared<sim::HubEmulator>(emulator_options());
                 auto bus =
                     std::make_unique<sim::EmulatedUsbBus>(std::vector<sim::EmulatedUsbDevice>{
                         {0x046d, 0xc077, nullptr}, {0x1209, 0x7357, emu}});
                 HubSourceOptions o;
                 o.id = "contract";
                 o.settings.rate_hz = 240;
                 return std::make_unique<HubMarkerSource>(
                     std::make_unique<hub::UsbTransport>(hub::UsbHubOptions{}, std::move(bus)), o);
               }});
#endif
  v.push_back({"c3d_playback", [] {
                 PlaybackOptions o;
                 o.id = "contract";
                 o.backend = "c3d-playback";
                 o.file = files().path() / "markers.c3d";
                 return std::make_unique<PlaybackMarkerSource>(o);
               }});
  v.push_back({"bvh_playback", [] {
                 PlaybackOptions o;
                 o.id = "contract";
                 o.backend = "bvh-playback";
                 o.file = files().path() / "performer.bvh";
                 return std::make_unique<PlaybackMarkerSource>(o);
               }});
  return v;
}

class MarkerContract : public ::testing::TestWithParam<Backend> {};

TEST_P(MarkerContract, DeliversOrderedFramesWithDeviceAndHostTimes) {
  auto src = GetParam().make();
  ASSERT_TRUE(src->open()) << src->health().last_error;
  EXPECT_EQ(src->health().state, DeviceState::kOpen);
  Frames frames;
  ASSERT_TRUE(src->start(frames.callback())) << src->health().last_error;
  EXPECT_EQ(src->health().state, DeviceState::kStreaming);
  ASSERT_TRUE(wait_for([&] { return frames.size() >= 20; })) << src->health().last_error;
  src->stop();
  const auto& f = frames.got;
  for (std::size_t i = 0; i < f.size(); ++i) {
    EXPECT_EQ(f[i]->source, "contract");
    // Markers, or for a skeletal source a pose of its skeleton.
    if (const auto* sk = src->skeletal()) {
      EXPECT_TRUE(f[i]->markers.empty());
      EXPECT_EQ(f[i]->pose.size(), static_cast<std::size_t>(sk->skeleton.channel_count()));
    } else {
      EXPECT_FALSE(f[i]->markers.empty());
      EXPECT_TRUE(f[i]->pose.empty());
    }
    EXPECT_GT(f[i]->host_receipt_ns, 0);
    if (i == 0) continue;
    EXPECT_EQ(f[i]->sequence, f[i - 1]->sequence + 1);
    EXPECT_GT(f[i]->device_time_us, f[i - 1]->device_time_us);
    EXPECT_GE(f[i]->host_receipt_ns, f[i - 1]->host_receipt_ns);
    EXPECT_EQ(f[i]->markers.size(), f[0]->markers.size());
  }
  // Positions are metres: a performer on a stage is within 10 m of the origin.
  for (const auto& m : f.back()->markers)
    if (m.valid()) {
      EXPECT_LT(m.position.norm(), 10.0f);
    }
}

TEST_P(MarkerContract, NoCallbackAfterStopAndHealthCountsDeliveries) {
  auto src = GetParam().make();
  Frames frames;
  ASSERT_TRUE(src->start(frames.callback())) << src->health().last_error;
  ASSERT_TRUE(wait_for([&] { return frames.size() >= 5; }));
  src->stop();
  const std::size_t n = frames.size();
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(frames.size(), n);
  const auto h = src->health();
  EXPECT_EQ(h.frames, n);
  EXPECT_EQ(h.drops + h.duplicates + h.late + h.errors, 0u);
  EXPECT_EQ(h.state, DeviceState::kOpen);
  src->close();
  EXPECT_EQ(src->health().state, DeviceState::kClosed);
}

TEST_P(MarkerContract, RefusesReconfigureWhileStreamingAndRestarts) {
  auto src = GetParam().make();
  Frames frames;
  ASSERT_TRUE(src->start(frames.callback()));
  EXPECT_EQ(src->configure(MarkerSettings{}).code(), Status::Code::kBusy);
  EXPECT_EQ(src->start(frames.callback()).code(), Status::Code::kBusy);
  src->stop();
  src->stop();
  Frames again;
  ASSERT_TRUE(src->start(again.callback())) << src->health().last_error;
  ASSERT_TRUE(wait_for([&] { return again.size() >= 3; }));
  src->close();
}

INSTANTIATE_TEST_SUITE_P(Backends, MarkerContract, ::testing::ValuesIn(backends()),
                         [](const auto& info) { return info.param.name; });

TEST(C3dPlayback, CarriesTheFilesPointsValidityAndUnits) {
  PlaybackOptions o;
  o.backend = "c3d-playback";
  o.file = files().path() / "markers.c3d";
  o.realtime = false;
  o.loop = false;
  PlaybackMarkerSource src(o);
  Frames frames;
  ASSERT_TRUE(src.start(frames.callback())) << src.health().last_error;
  ASSERT_TRUE(wait_for([&] { return src.finished(); }));
  src.stop();
  ASSERT_EQ(frames.size(), 60u);
  EXPECT_NEAR(frames.got[7]->markers[0].position.x(), 0.007f, 1e-6f);  // mm -> m
  EXPECT_NEAR(frames.got[7]->markers[0].position.z(), 1.0f, 1e-6f);
  EXPECT_FALSE(frames.got[10]->markers[1].valid());
  EXPECT_TRUE(frames.got[11]->markers[1].valid());
  EXPECT_EQ(frames.got[59]->device_time_us, std::llround(59 * 1e6 / 240.0));
}

TEST(BvhPlayback, PlaysTheClipsOwnSkeletonAndChannels) {
  const auto clip = motion::read_bvh(files().path() / "performer.bvh");
  PlaybackOptions o;
  o.backend = "bvh-playback";
  o.file = files().path() / "performer.bvh";
  o.realtime = false;
  o.loop = false;
  PlaybackMarkerSource src(o);
  Frames frames;
  ASSERT_TRUE(src.start(frames.callback())) << src.health().last_error;
  ASSERT_TRUE(wait_for([&] { return src.finished(); }));
  src.stop();
  ASSERT_NE(src.skeletal(), nullptr);
  EXPECT_EQ(src.skeletal()->skeleton.size(), clip.skeleton.size());
  EXPECT_EQ(src.skeletal()->rate_hz, clip.rate());
  ASSERT_EQ(frames.size(), static_cast<std::size_t>(clip.frame_count()));
  for (int t = 0; t < clip.frame_count(); t += 7) {
    const auto want = clip.frame(t);
    EXPECT_EQ(frames.got[static_cast<std::size_t>(t)]->sequence, static_cast<std::uint64_t>(t));
    EXPECT_EQ(frames.got[static_cast<std::size_t>(t)]->pose,
              std::vector<double>(want.begin(), want.end()));
  }
}

TEST(C3dPlayback, ReadsARealViconFile) {
  auto file = test::shared_data_file("c3d/Vicon.c3d");
  if (!file) GTEST_SKIP() << test::skip_reason();
  PlaybackOptions o;
  o.backend = "c3d-playback";
  o.file = *file;
  o.realtime = false;
  o.max_frames = 50;
  PlaybackMarkerSource src(o);
  Frames frames;
  ASSERT_TRUE(src.start(frames.callback())) << src.health().last_error;
  ASSERT_TRUE(wait_for([&] { return src.finished(); }));
  src.stop();
  EXPECT_EQ(frames.size(), 50u);
  EXPECT_GT(src.info().details.count("markers"), 0u);
}

TEST(Playback, BadFilesAreClearErrors) {
  const auto bad = files().path() / "bad.bvh";
  std::ofstream(bad) << "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n";
  PlaybackOptions o;
  o.backend = "bvh-playback";
  o.file = bad;
  PlaybackMarkerSource src(o);
  Status s = src.open();
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("bad.bvh:"), std::string::npos) << s.message();
  o.file = files().path() / "missing.c3d";
  o.backend = "c3d-playback";
  PlaybackMarkerSource missing(o);
  EXPECT_EQ(missing.open().code(), Status::Code::kNotFound);
}

#ifdef TOONSTAGE_HAVE_LIBUSB
TEST(UsbHub, NoHubOnTheBusIsAClearError) {
  auto bus = std::make_unique<sim::EmulatedUsbBus>(
      std::vector<sim::EmulatedUsbDevice>{{0x046d, 0xc077, nullptr}});
  hub::UsbTransport t(hub::UsbHubOptions{}, std::move(bus));
  const Status s = t.connect();
  EXPECT_EQ(s.code(), Status::Code::kNotFound);
  EXPECT_EQ(s.message(), "usb 1209:7357: no marker hub on the USB bus (1 USB devices seen)");
}

TEST(UsbHub, SelectsByVidPidAndSerial) {
  hub::UsbHubOptions o;
  ASSERT_TRUE(hub::parse_usb_device_spec("1209:7357", &o));
  ASSERT_TRUE(hub::parse_usb_device_spec("EMU-B", &o));
  EXPECT_FALSE(hub::parse_usb_device_spec("12:34:56", &o));
  auto a = emulator_options(), b = emulator_options();
  a.serial = "EMU-A";
  b.serial = "EMU-B";
  auto ea = std::make_shared<sim::HubEmulator>(a), eb = std::make_shared<sim::HubEmulator>(b);
  auto bus = std::make_unique<sim::EmulatedUsbBus>(
      std::vector<sim::EmulatedUsbDevice>{{0x1209, 0x7357, ea}, {0x1209, 0x7357, eb}});
  HubMarkerSource src(std::make_unique<hub::UsbTransport>(o, std::move(bus)), HubSourceOptions{});
  ASSERT_TRUE(src.open()) << src.health().last_error;
  EXPECT_EQ(src.info().serial, "EMU-B");
  EXPECT_EQ(src.info().details.at("transport"), "usb 1209:7357 serial EMU-B");
  o.serial = "EMU-Z";
  auto bus2 = std::make_unique<sim::EmulatedUsbBus>(
      std::vector<sim::EmulatedUsbDevice>{{0x1209, 0x7357, ea}});
  hub::UsbTransport t(o, std::move(bus2));
  EXPECT_NE(t.connect().message().find("1 hub(s) with another serial"), std::string::npos);
}

TEST(UsbHub, UnplugCompletesTransfersWithNoDeviceAndHotplugBringsItBack) {
  auto o = emulator_options();
  o.realtime = false;
  o.max_frames = 200;
  o.faults.unplug = {{60, 300ms}};
  o.faults.drop = {20};
  o.faults.corrupt = {100};
  auto emu = std::make_shared<sim::HubEmulator>(o);
  auto bus = std::make_unique<sim::EmulatedUsbBus>(
      std::vector<sim::EmulatedUsbDevice>{{0x1209, 0x7357, emu}});
  HubSourceOptions so;
  so.backoff.initial = 2000ms;  // only the hotplug arrival can bring it back within the test's wait
  so.backoff.max = 2000ms;
  HubMarkerSource src(std::make_unique<hub::UsbTransport>(hub::UsbHubOptions{}, std::move(bus)),
                      so);
  Frames frames;
  ASSERT_TRUE(src.start(frames.callback()));
  ASSERT_TRUE(wait_for([&] { return frames.size() == 198; }, 1500ms))
      << frames.size() << " " << src.health().last_error;
  const auto h = src.health();
  EXPECT_EQ(h.reconnects, 1u);
  EXPECT_EQ(h.drops, 2u);
  EXPECT_EQ(h.counters.at("crc_errors"), 1u);
  EXPECT_EQ(h.errors, 2u) << "the unplug and the CRC error, each reported once";
  src.close();
}

// A stage powered up before its hub: start() succeeds, the source says it waits, and the hub's
// hotplug arrival brings it in (the backoff alone would not within the test's wait).
TEST(UsbHub, StartsWithoutTheHubAndConnectsWhenItIsPluggedIn) {
  auto o = emulator_options();
  o.faults.absent_at_start = 700ms;
  auto emu = std::make_shared<sim::HubEmulator>(o);
  auto bus = std::make_unique<sim::EmulatedUsbBus>(
      std::vector<sim::EmulatedUsbDevice>{{0x046d, 0xc077, nullptr}, {0x1209, 0x7357, emu}});
  HubSourceOptions so;
  so.backoff.initial = 3000ms;
  so.backoff.max = 3000ms;
  HubMarkerSource src(std::make_unique<hub::UsbTransport>(hub::UsbHubOptions{}, std::move(bus)),
                      so);
  EXPECT_EQ(src.open().code(), Status::Code::kNotFound);
  EXPECT_TRUE(src.waits_for_device());
  Frames frames;
  ASSERT_TRUE(src.start(frames.callback()));
  auto h = src.health();
  EXPECT_EQ(h.state, DeviceState::kReconnecting);
  EXPECT_NE(h.last_error.find("no marker hub on the USB bus"), std::string::npos) << h.last_error;
  EXPECT_FALSE(src.connected_once());
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(frames.size(), 0u);
  ASSERT_TRUE(wait_for([&] { return frames.size() >= 50; }, 2000ms))
      << frames.size() << " " << src.health().last_error;
  h = src.health();
  EXPECT_EQ(h.state, DeviceState::kStreaming);
  EXPECT_EQ(h.reconnects, 0u) << "never lost, so not a reconnect";
  EXPECT_TRUE(src.connected_once());
  EXPECT_EQ(src.info().serial, "EMU-CONTRACT");
  src.close();
}

TEST(UsbHub, WithoutWaitingStartFailsWhenTheHubIsAbsent) {
  auto bus = std::make_unique<sim::EmulatedUsbBus>(
      std::vector<sim::EmulatedUsbDevice>{{0x046d, 0xc077, nullptr}});
  HubSourceOptions so;
  so.wait_for_device = false;
  HubMarkerSource src(std::make_unique<hub::UsbTransport>(hub::UsbHubOptions{}, std::move(bus)),
                      so);
  Frames frames;
  EXPECT_EQ(src.start(frames.callback()).code(), Status::Code::kNotFound);
}
#endif

// Stopped while still waiting: stop() ends the search at once and no callback ever runs.
TEST(HubSource, StopWhileWaitingForTheHubReturnsPromptly) {
  auto o = emulator_options();
  o.faults.absent_at_start = 60s;
  auto emu = std::make_shared<sim::HubEmulator>(o);
  HubMarkerSource src(sim::make_emulator_transport(emu), HubSourceOptions{});
  Frames frames;
  ASSERT_TRUE(src.start(frames.callback()));
  std::this_thread::sleep_for(200ms);
  const auto t0 = std::chrono::steady_clock::now();
  src.stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);
  EXPECT_EQ(frames.size(), 0u);
  src.close();
}

}  // namespace
}  // namespace toonstage::drivers
