#pragma once
// File playback as a MarkerSource: "c3d-playback" (the file's own labelled points and
// residuals, in metres) and "bvh-playback" (a skeletal source: the clip's own skeleton and
// channels, in the file's units; skeletal()). Frames come at the file's native rate (or
// `rate_hz`), in real time or as fast as the consumer takes them, optionally looped; the frame
// sequence is the file's frame index (counting on past the end when looping).
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include "drivers/common/playback_thread.hpp"
#include "drivers/markers/marker_source.hpp"

namespace toonstage::drivers {

struct PlaybackOptions {
  std::string id = "playback";
  std::string backend = "c3d-playback";  // or "bvh-playback"
  std::filesystem::path file;
  // Metres per file unit; 0 = from the file (C3D POINT:UNITS; BVH: CMU cgspeed units when the
  // rest pose spans more than 5 units, else metres).
  double metres_per_unit = 0.0;
  bool realtime = true;
  bool loop = true;
  std::uint64_t max_frames = 0;  // stop after this many (0: the file, or endless when looping)
};

class PlaybackMarkerSource final : public MarkerSource {
 public:
  explicit PlaybackMarkerSource(PlaybackOptions options);
  ~PlaybackMarkerSource() override;
  const std::string& id() const override { return options_.id; }
  // Reads and checks the file; a parse error comes back as kInvalidArgument naming file and
  // line or byte offset.
  Status open() override;
  // rate_hz > 0 overrides the native rate; triggers are not available from a file.
  Status configure(const MarkerSettings& settings) override;
  Status start(MarkerCallback on_frame) override;
  void stop() override;
  void close() override;
  Health health() const override;
  DeviceInfo info() const override;
  std::vector<std::string> labels() const override { return labels_; }
  const SkeletalStream* skeletal() const override { return skeletal_ ? &*skeletal_ : nullptr; }
  bool finished() const override { return finished_.load(); }
  std::size_t frame_count() const;

 private:
  void run();
  PlaybackOptions options_;
  MarkerSettings settings_;
  double native_rate_ = 0.0;
  std::vector<std::vector<stage::Marker>> frames_;  // decoded once at open() (C3D)
  std::vector<std::string> labels_;
  std::optional<SkeletalStream> skeletal_;  // BVH: the clip's skeleton ...
  std::vector<std::vector<double>> poses_;  // ... and its frames
  HealthTracker health_;
  MarkerCallback on_frame_;
  PlaybackThread thread_;
  std::atomic<bool> finished_{false};
  bool opened_ = false;
};

}  // namespace toonstage::drivers
