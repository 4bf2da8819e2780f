#include "drivers/markers/playback/playback_source.hpp"

#include <cmath>

#include "core/common/log.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"
#include "core/motion/marker_set.hpp"  // kCmuMetresPerUnit

namespace toonstage::drivers {
namespace {

auto logger() {
  return log::get("playback");
}

double c3d_metres_per_unit(const std::string& units) {
  if (units == "mm") return 0.001;
  if (units == "cm") return 0.01;
  if (units == "m") return 1.0;
  if (units == "in") return 0.0254;
  return 0.001;  // C3D's convention when POINT:UNITS is missing or odd
}

}  // namespace

PlaybackMarkerSource::PlaybackMarkerSource(PlaybackOptions options) : options_(std::move(options)) {
  settings_.rate_hz = 0;
}

PlaybackMarkerSource::~PlaybackMarkerSource() {
  close();
}

Status PlaybackMarkerSource::open() {
  if (opened_) return Status::ok();
  frames_.clear();
  poses_.clear();
  skeletal_.reset();
  try {
    if (options_.backend == "c3d-playback") {
      const motion::C3dFile f = motion::read_c3d(options_.file);
      const double scale =
          options_.metres_per_unit > 0 ? options_.metres_per_unit : c3d_metres_per_unit(f.units);
      native_rate_ = f.rate;
      labels_ = f.labels;
      frames_.resize(static_cast<std::size_t>(f.frame_count()));
      for (int t = 0; t < f.frame_count(); ++t) {
        auto& fr = frames_[static_cast<std::size_t>(t)];
        fr.resize(static_cast<std::size_t>(f.point_count()));
        for (int m = 0; m < f.point_count(); ++m) {
          auto& mk = fr[static_cast<std::size_t>(m)];
          mk.id = static_cast<std::uint32_t>(m);
          const bool valid = f.valid.size() == 0 || f.valid(t, m) != 0;
          mk.position = (f.point(t, m) * scale).cast<float>();
          mk.residual = valid ? std::max(0.0f, f.residuals.size()
                                                   ? f.residuals(t, m) * static_cast<float>(scale)
                                                   : 0.0f)
                              : -1.0f;
        }
      }
    } else if (options_.backend == "bvh-playback") {
      const motion::MotionClip clip = motion::read_bvh(options_.file);
      double scale = options_.metres_per_unit;
      if (scale <= 0) {
        // A person is 1-2 m tall; a rest pose spanning more than 5 units is not in metres, and
        // the CMU cgspeed conversion is by far the most common such file.
        const Eigen::MatrixX3d rest = motion::rest_positions(clip.skeleton);
        const double extent = (rest.colwise().maxCoeff() - rest.colwise().minCoeff()).maxCoeff();
        scale = extent > 5.0 ? motion::kCmuMetresPerUnit : 1.0;
      }
      native_rate_ = clip.rate();
      skeletal_ = SkeletalStream{clip.skeleton, clip.rate(), scale};
      poses_.resize(static_cast<std::size_t>(clip.frame_count()));
      for (int t = 0; t < clip.frame_count(); ++t) {
        const auto f = clip.frame(t);
        poses_[static_cast<std::size_t>(t)].assign(f.begin(), f.end());
      }
    } else {
      return {Status::Code::kInvalidArgument,
              options_.id + ": unknown playback backend '" + options_.backend + "'"};
    }
  } catch (const std::exception& e) {  // ParseError names file and line/offset
    health_.on_error(e.what());
    health_.set_state(DeviceState::kFailed);
    return {std::filesystem::exists(options_.file) ? Status::Code::kInvalidArgument
                                                   : Status::Code::kNotFound,
            options_.id + ": " + e.what()};
  }
  if (frame_count() == 0)
    return {Status::Code::kInvalidArgument,
            options_.id + ": " + options_.file.string() + ": no frames"};
  if (!(native_rate_ > 0) || native_rate_ > 100000)
    return {Status::Code::kInvalidArgument,
            options_.id + ": " + options_.file.string() + ": bad frame rate"};
  opened_ = true;
  health_.set_state(DeviceState::kOpen);
  if (skeletal_) {
    logger()->info("{}: {} frames of a {}-joint skeleton at {} Hz from {}", options_.id,
                   poses_.size(), skeletal_->skeleton.size(), native_rate_, options_.file.string());
  } else {
    logger()->info("{}: {} frames of {} markers at {} Hz from {}", options_.id, frames_.size(),
                   labels_.size(), native_rate_, options_.file.string());
  }
  return Status::ok();
}

Status PlaybackMarkerSource::configure(const MarkerSettings& settings) {
  if (thread_.running()) return {Status::Code::kBusy, options_.id + ": configure while playing"};
  if (settings.trigger != MarkerTrigger::kFreeRun)
    return {Status::Code::kUnsupported, options_.id + ": a file cannot follow a trigger"};
  settings_ = settings;
  return Status::ok();
}

Status PlaybackMarkerSource::start(MarkerCallback on_frame) {
  if (thread_.running()) return {Status::Code::kBusy, options_.id + ": already started"};
  if (Status s = open(); !s) return s;
  on_frame_ = std::move(on_frame);
  finished_ = false;
  health_.set_state(DeviceState::kStreaming);
  thread_.start([this] { run(); });
  return Status::ok();
}

void PlaybackMarkerSource::run() {
  const double rate = settings_.rate_hz > 0 ? settings_.rate_hz : native_rate_;
  for (std::uint64_t k = 0;; ++k) {
    if (options_.max_frames && k >= options_.max_frames) break;
    if (!options_.loop && k >= frame_count()) break;
    if (!thread_.wait_due(k, rate, options_.realtime)) return;
    auto f = std::make_shared<stage::MarkerFrame>();
    f->source = options_.id;
    f->sequence = k;
    f->device_time_us =
        static_cast<std::int64_t>(std::llround(static_cast<double>(k) * 1e6 / rate));
    f->host_receipt_ns = stage::monotonic_now_ns();
    if (skeletal_) {
      f->pose = poses_[k % poses_.size()];
    } else {
      f->markers = frames_[k % frames_.size()];
    }
    health_.on_frame(f->host_receipt_ns);
    if (on_frame_) {
      try {
        on_frame_(std::move(f));
      } catch (const std::exception& e) {
        health_.on_error(std::string("frame callback threw: ") + e.what());
      }
    }
  }
  finished_ = true;
}

void PlaybackMarkerSource::stop() {
  if (!thread_.running()) return;
  thread_.stop();
  health_.set_state(opened_ ? DeviceState::kOpen : DeviceState::kClosed);
}

void PlaybackMarkerSource::close() {
  stop();
  opened_ = false;
  health_.set_state(DeviceState::kClosed);
}

std::size_t PlaybackMarkerSource::frame_count() const {
  return skeletal_ ? poses_.size() : frames_.size();
}

Health PlaybackMarkerSource::health() const {
  return health_.snapshot();
}

DeviceInfo PlaybackMarkerSource::info() const {
  DeviceInfo d;
  d.backend = options_.backend;
  d.id = options_.id;
  d.model = options_.file.filename().string();
  d.details["file"] = options_.file.string();
  d.details["frames"] = std::to_string(frame_count());
  if (skeletal_) {
    d.details["joints"] = std::to_string(skeletal_->skeleton.size());
  } else {
    d.details["markers"] = std::to_string(labels_.size());
  }
  d.details["rate_hz"] = std::to_string(native_rate_);
  d.details["realtime"] = options_.realtime ? "yes" : "no";
  return d;
}

}  // namespace toonstage::drivers
