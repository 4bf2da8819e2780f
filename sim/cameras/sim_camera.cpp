#include "sim/cameras/sim_camera.hpp"

#include <pthread.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <deque>

#include "core/common/log.hpp"
#include "core/common/thread_priority.hpp"

namespace toonstage::sim {
namespace {

auto logger() {
  return log::get("sim-camera");
}

constexpr int kBitBlock = 8;  // pixels per bit of the sequence stamp
constexpr int kStampBits = 32;

std::chrono::steady_clock::time_point at(stage::Nanos ns) {
  return std::chrono::steady_clock::time_point(std::chrono::nanoseconds(ns));
}

class TestPattern final : public FrameSource {
 public:
  TestPattern(int w, int h) : w_(w), h_(h) {}
  Status render(double t, std::uint64_t sequence, cv::Mat& bgr) override {
    bgr.create(h_, w_, CV_8UC3);
    const int shift = static_cast<int>(std::lround(t * 60.0));
    for (int y = 0; y < h_; ++y) {
      auto* row = bgr.ptr<cv::Vec3b>(y);
      for (int x = 0; x < w_; ++x)
        row[x] = cv::Vec3b(static_cast<std::uint8_t>((x + shift) & 0xFF),
                           static_cast<std::uint8_t>((y * 2) & 0xFF),
                           static_cast<std::uint8_t>(((x + y) / 4 + shift) & 0xFF));
    }
    // The sequence stamp: 32 black/white blocks that survive YUYV and JPEG.
    for (int b = 0; b < kStampBits && (b + 1) * kBitBlock <= w_ && kBitBlock <= h_; ++b) {
      const bool one = (sequence >> b) & 1u;
      cv::rectangle(bgr, cv::Rect(b * kBitBlock, 0, kBitBlock, kBitBlock),
                    one ? cv::Scalar(255, 255, 255) : cv::Scalar(0, 0, 0), cv::FILLED);
    }
    return Status::ok();
  }

 private:
  int w_, h_;
};

}  // namespace

FrameSourceFactory test_pattern_source() {
  return [](const drivers::CameraSettings& s) -> std::unique_ptr<FrameSource> {
    return std::make_unique<TestPattern>(s.width, s.height);
  };
}

std::uint64_t read_pattern_sequence(const cv::Mat& image) {
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else
    grey = image;
  std::uint64_t v = 0;
  for (int b = 0; b < kStampBits && (b + 1) * kBitBlock <= grey.cols; ++b) {
    const int c = grey.at<std::uint8_t>(kBitBlock / 2, b * kBitBlock + kBitBlock / 2);
    if (c > 128) v |= 1ull << b;
  }
  return v;
}

SimCamera::SimCamera(SimCameraOptions options)
    : options_(std::move(options)), rng_(options_.seed) {}

SimCamera::~SimCamera() {
  close();
}

Status SimCamera::open() {
  if (!options_.source) return {Status::Code::kInvalidArgument, options_.id + ": no frame source"};
  opened_ = true;
  health_.set_state(drivers::DeviceState::kOpen);
  return Status::ok();
}

Status SimCamera::configure(const drivers::CameraSettings& settings) {
  if (thread_.joinable()) return {Status::Code::kBusy, options_.id + ": configure while streaming"};
  if (settings.width <= 0 || settings.height <= 0 || settings.width > 8192 ||
      settings.height > 8192)
    return {Status::Code::kInvalidArgument, options_.id + ": bad size"};
  if (settings.fps <= 0 || settings.fps > 1000)
    return {Status::Code::kInvalidArgument, options_.id + ": fps out of (0, 1000]"};
  options_.settings = settings;
  // The sim renders BGR; grey is the only other format it produces directly.
  if (options_.settings.format != stage::PixelFormat::kGray8)
    options_.settings.format = stage::PixelFormat::kBgr8;
  return Status::ok();
}

Status SimCamera::start(drivers::CameraCallback on_frame) {
  if (!opened_) {
    if (Status s = open(); !s) return s;
  }
  if (thread_.joinable()) return {Status::Code::kBusy, options_.id + ": already started"};
  on_frame_ = std::move(on_frame);
  {
    std::lock_guard lock(mutex_);
    stop_ = false;
    triggers_.clear();
  }
  start_ns_ = stage::monotonic_now_ns();
  health_.set_state(drivers::DeviceState::kStreaming);
  thread_ = std::thread([this] { run(); });
  return Status::ok();
}

Status SimCamera::software_trigger() {
  if (options_.settings.trigger != drivers::CameraTrigger::kSoftware)
    return {Status::Code::kInvalidArgument, options_.id + ": not in software trigger mode"};
  {
    std::lock_guard lock(mutex_);
    triggers_.emplace_back(stage::monotonic_now_ns(), std::nullopt);
  }
  cv_.notify_all();
  return Status::ok();
}

void SimCamera::hardware_trigger(std::uint64_t count, stage::Nanos edge_ns) {
  if (options_.settings.trigger != drivers::CameraTrigger::kHardware) return;
  {
    std::lock_guard lock(mutex_);
    // A camera still busy with earlier exposures misses an edge, as a real sensor does when
    // triggered faster than it can read out (counted; nothing piles up to render later).
    if (triggers_.size() < 2) {
      triggers_.emplace_back(edge_ns, count);
    } else {
      health_.add_counter("missed_triggers");
    }
  }
  cv_.notify_all();
}

void SimCamera::run() {
  // A simulated camera stands in for a separate device: it must not take CPU from the stage's
  // real-time path (its renderer's threads inherit this).
  set_thread_niceness(kBestEffortNiceness);
  pthread_setname_np(pthread_self(), ("sim-" + options_.id).substr(0, 15).c_str());
  source_ = options_.source(options_.settings);
  if (!source_) {
    logger()->error("{}: frame source failed to start", options_.id);
    health_.on_error(options_.id + ": frame source failed to start");
    health_.set_state(drivers::DeviceState::kFailed);
    return;
  }
  const auto& st = options_.settings;
  const double period_ns = 1e9 / st.fps;
  start_ns_ = stage::monotonic_now_ns();  // after the (possibly slow) source set-up
  std::uint64_t k = 0;
  std::deque<std::pair<stage::Nanos, std::shared_ptr<stage::CameraFrame>>> outbox;
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  for (;;) {
    std::vector<std::pair<stage::Nanos, std::optional<std::uint64_t>>> todo;
    {
      std::unique_lock lock(mutex_);
      stage::Nanos wake = std::numeric_limits<stage::Nanos>::max();
      const bool free_run = st.trigger == drivers::CameraTrigger::kFreeRun &&
                            (!options_.max_frames || sequence_ < options_.max_frames);
      const stage::Nanos due =
          start_ns_ + static_cast<stage::Nanos>(std::llround(static_cast<double>(k) * period_ns));
      if (free_run) wake = due;
      if (!outbox.empty()) wake = std::min(wake, outbox.front().first);
      if (wake == std::numeric_limits<stage::Nanos>::max())
        wake = stage::monotonic_now_ns() + 50'000'000;
      cv_.wait_until(lock, at(wake), [&] { return stop_ || !triggers_.empty(); });
      if (stop_) break;
      todo.assign(triggers_.begin(), triggers_.end());
      triggers_.clear();
      const stage::Nanos now = stage::monotonic_now_ns();
      if (free_run && now >= due) {
        todo.emplace_back(due, std::nullopt);
        ++k;
        // Fell more than a period behind (slow render, VM jitter): like a camera that cannot
        // keep up, expose the next frame on the next period instead of catching up in a burst.
        const auto behind = static_cast<std::uint64_t>(static_cast<double>(now - due) / period_ns);
        if (behind > 0) {
          k += behind;
          health_.add_counter("late_exposures", behind);
        }
      }
    }
    for (const auto& [when, trig] : todo) {
      if (stop_requested()) break;  // stop() waits for one frame at most
      const std::uint64_t seq = sequence_++;
      if (options_.drop.count(seq) || (options_.drop_prob > 0 && uni(rng_) < options_.drop_prob)) {
        ++dropped_;
        continue;  // never delivered: downstream sees the sequence gap
      }
      auto f = std::make_shared<stage::CameraFrame>();
      f->camera = options_.id;
      f->sequence = seq;
      f->device_time_ns = when;  // the sim's device clock is the host clock
      f->trigger_count = trig;
      cv::Mat img;
      if (Status s = source_->render(static_cast<double>(when - start_ns_) * 1e-9, seq, img); !s) {
        logger()->warn("{}: render: {}", options_.id, s.message());
        health_.on_error(options_.id + ": render: " + s.message());
        continue;
      }
      if (st.format == stage::PixelFormat::kGray8 && img.channels() == 3)
        cv::cvtColor(img, f->image, cv::COLOR_BGR2GRAY);
      else
        f->image = std::move(img);
      outbox.emplace_back(when + options_.delay.count() * 1'000'000, std::move(f));
    }
    const stage::Nanos now = stage::monotonic_now_ns();
    while (!outbox.empty() && outbox.front().first <= now) {
      auto f = std::move(outbox.front().second);
      outbox.pop_front();
      f->host_receipt_ns = stage::monotonic_now_ns();
      health_.on_frame(f->host_receipt_ns);
      if (on_frame_) {
        try {
          on_frame_(std::move(f));
        } catch (const std::exception& e) {
          health_.on_error(std::string("frame callback threw: ") + e.what());
        }
      }
    }
  }
  source_.reset();  // on the thread that made it
}

bool SimCamera::stop_requested() {
  std::lock_guard lock(mutex_);
  return stop_;
}

void SimCamera::stop() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
  health_.set_state(drivers::DeviceState::kOpen);
}

void SimCamera::close() {
  stop();
  opened_ = false;
  health_.set_state(drivers::DeviceState::kClosed);
}

drivers::Health SimCamera::health() const {
  auto h = health_.snapshot();
  h.drops = dropped_.load();  // the sim knows its drops exactly
  return h;
}

drivers::DeviceInfo SimCamera::info() const {
  drivers::DeviceInfo d;
  d.backend = "sim";
  d.id = options_.id;
  d.model = "toonstage simulated camera";
  d.details["size"] =
      std::to_string(options_.settings.width) + "x" + std::to_string(options_.settings.height);
  d.details["fps"] = std::to_string(options_.settings.fps);
  d.details["trigger"] = drivers::to_string(options_.settings.trigger);
  return d;
}

}  // namespace toonstage::sim
