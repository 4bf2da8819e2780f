#include "drivers/surfaces/surface_playback.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>

#include "core/common/log.hpp"
#include "core/surface/mesh_io.hpp"

namespace toonstage::drivers {

double sequence_rate_hz(const std::filesystem::path& folder) {
  const auto file = folder / "sequence.json";
  if (!std::filesystem::exists(file)) return 0.0;
  std::ifstream in(file);
  const auto j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("rate_hz") || !j["rate_hz"].is_number() ||
      !(j["rate_hz"].get<double>() > 0) || !std::isfinite(j["rate_hz"].get<double>()))
    throw Error(file.string() + ": no positive rate_hz in it");
  return j["rate_hz"].get<double>();
}

SurfacePlayback::SurfacePlayback(SurfacePlaybackOptions options) : options_(std::move(options)) {}

SurfacePlayback::~SurfacePlayback() {
  close();
}

Status SurfacePlayback::open() {
  if (reader_) return Status::ok();
  try {
    rate_ = options_.rate_hz > 0 ? options_.rate_hz : sequence_rate_hz(options_.folder);
    if (!(rate_ > 0) || rate_ > 1000)
      return {
          Status::Code::kInvalidArgument,
          options_.id + ": " + options_.folder.string() +
              ": the sequence's rate is unknown (no sequence.json): set surface.source.rate_hz"};
    auto reader = std::make_unique<surface::MeshSequenceReader>(options_.folder);
    const surface::TriMesh first = reader->read(0);  // ParseError names file and line
    if (first.face_count() == 0)
      return {Status::Code::kInvalidArgument,
              options_.id + ": " + reader->frame_path(0).string() + ": no triangles"};
    faces_ = first.F;
    frames_ = reader->frame_count();
    reader_ = std::move(reader);
  } catch (const std::exception& e) {
    health_.on_error(e.what());
    health_.set_state(DeviceState::kFailed);
    return {std::filesystem::exists(options_.folder) ? Status::Code::kInvalidArgument
                                                     : Status::Code::kNotFound,
            options_.id + ": " + e.what()};
  }
  health_.set_state(DeviceState::kOpen);
  log::get("playback")
      ->info("{}: {} surface frames of {} triangles at {} Hz from {}", options_.id, frames_,
             faces_.rows(), rate_, options_.folder.string());
  return Status::ok();
}

Status SurfacePlayback::start(SurfaceCallback on_frame) {
  if (thread_.running()) return {Status::Code::kBusy, options_.id + ": already started"};
  if (Status s = open(); !s) return s;
  on_frame_ = std::move(on_frame);
  finished_ = false;
  health_.set_state(DeviceState::kStreaming);
  thread_.start([this] { run(); });
  return Status::ok();
}

void SurfacePlayback::run() {
  for (std::uint64_t k = 0;; ++k) {
    if (!options_.loop && k >= static_cast<std::uint64_t>(frames_)) break;
    if (!thread_.wait_due(k, rate_, options_.realtime)) return;
    auto f = std::make_shared<SurfaceFrame>();
    f->source = options_.id;
    f->sequence = k;
    f->device_time_us =
        static_cast<std::int64_t>(std::llround(static_cast<double>(k) * 1e6 / rate_));
    try {
      surface::TriMesh m = reader_->read(static_cast<int>(k % static_cast<std::uint64_t>(frames_)));
      f->vertices = std::move(m.V);
      f->colours = std::move(m.C);
    } catch (const std::exception& e) {
      health_.on_error(e.what());  // a bad frame is skipped, the stream goes on
      continue;
    }
    f->host_receipt_ns = stage::monotonic_now_ns();
    health_.on_frame(f->host_receipt_ns);
    if (on_frame_) on_frame_(std::move(f));
  }
  finished_ = true;
}

void SurfacePlayback::stop() {
  if (!thread_.running()) return;
  thread_.stop();
  health_.set_state(reader_ ? DeviceState::kOpen : DeviceState::kClosed);
}

void SurfacePlayback::close() {
  stop();
  reader_.reset();
  health_.set_state(DeviceState::kClosed);
}

DeviceInfo SurfacePlayback::info() const {
  DeviceInfo d;
  d.backend = "surface-playback";
  d.id = options_.id;
  d.model = options_.folder.filename().string();
  d.details["folder"] = options_.folder.string();
  d.details["frames"] = std::to_string(frames_);
  d.details["triangles"] = std::to_string(faces_.rows());
  d.details["rate_hz"] = std::to_string(rate_);
  return d;
}

}  // namespace toonstage::drivers
