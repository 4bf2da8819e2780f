#pragma once
// The simulated camera ("sim" backend): renders frames from a FrameSource at a set rate (or on
// each trigger), stamps them with the host clock as its device clock, and can drop or delay
// frames to exercise everything downstream. The FrameSource is the seam between timing and
// pixels: tests use the GL-free test pattern; the stage uses the performer rendered photo-real
// through core/render from a calibrated core/appearance Camera (performer_source.hpp).
#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <thread>

#include "drivers/cameras/camera_device.hpp"

namespace toonstage::sim {

// Produces the image of instant `t` (seconds since start). Created and used on the camera's own
// thread (an EGL context belongs to the thread that made it).
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // BGR8 image of settings.width x settings.height.
  virtual Status render(double t, std::uint64_t sequence, cv::Mat& bgr) = 0;
};
using FrameSourceFactory =
    std::function<std::unique_ptr<FrameSource>(const drivers::CameraSettings& settings)>;

// A GL-free moving pattern with the sequence number written into the first row (as 8 bytes,
// little endian), so a test can tell which frame it got.
FrameSourceFactory test_pattern_source();
// Reads back the sequence number test_pattern_source() wrote into an image (BGR or grey).
std::uint64_t read_pattern_sequence(const cv::Mat& image);

struct SimCameraOptions {
  std::string id = "sim-cam";
  drivers::CameraSettings settings;
  FrameSourceFactory source = test_pattern_source();
  std::set<std::uint64_t> drop;        // sequence numbers never delivered
  double drop_prob = 0.0;              // random drops (seeded)
  std::chrono::milliseconds delay{0};  // added delivery latency (device time unchanged)
  std::uint64_t seed = 1;
  std::uint64_t max_frames = 0;  // stop after this many (0: endless)
};

class SimCamera final : public drivers::CameraDevice {
 public:
  explicit SimCamera(SimCameraOptions options);
  ~SimCamera() override;
  const std::string& id() const override { return options_.id; }
  Status open() override;
  Status configure(const drivers::CameraSettings& settings) override;
  const drivers::CameraSettings& settings() const override { return options_.settings; }
  Status start(drivers::CameraCallback on_frame) override;
  void stop() override;
  void close() override;
  Status software_trigger() override;
  // An edge on the (simulated) trigger line, kHardware mode: exposes one frame stamped
  // `edge_ns` with trigger_count `count`.
  void hardware_trigger(std::uint64_t count, stage::Nanos edge_ns);
  drivers::Health health() const override;
  drivers::DeviceInfo info() const override;
  std::uint64_t dropped_injected() const { return dropped_.load(); }

 private:
  void run();
  void expose(stage::Nanos when, std::optional<std::uint64_t> trigger);

  SimCameraOptions options_;
  drivers::HealthTracker health_;
  drivers::CameraCallback on_frame_;
  std::unique_ptr<FrameSource> source_;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  bool stop_requested();
  bool opened_ = false;
  std::deque<std::pair<stage::Nanos, std::optional<std::uint64_t>>> triggers_;
  std::uint64_t sequence_ = 0;
  stage::Nanos start_ns_ = 0;
  std::mt19937_64 rng_;
  std::atomic<std::uint64_t> dropped_{0};
};

}  // namespace toonstage::sim
