#pragma once
// File playback as a MarkerSource: "c3d-playback" (the file's own labelled points and
// residuals) and "bvh-playback" (virtual markers of a marker set on the clip's skeleton). Frames
// come at the file's native rate (or `rate_hz`), in real time or as fast as the consumer takes
// them, optionally looped. Positions are delivered in metres.
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <thread>

#include "drivers/markers/marker_source.hpp"

namespace toonstage::drivers {

struct PlaybackOptions {
  std::string id = "playback";
  std::string backend = "c3d-playback";  // or "bvh-playback"
  std::filesystem::path file;
  std::filesystem::path marker_set;  // bvh: YAML marker set; "" = the built-in CMU-31 set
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
  std::size_t frame_count() const { return frames_.size(); }
  bool finished() const { return finished_.load(); }

 private:
  void run();
  PlaybackOptions options_;
  MarkerSettings settings_;
  double native_rate_ = 0.0;
  std::vector<std::vector<stage::Marker>> frames_;  // decoded once at open()
  std::vector<std::string> labels_;
  HealthTracker health_;
  MarkerCallback on_frame_;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::atomic<bool> finished_{false};
  bool opened_ = false;
};

}  // namespace toonstage::drivers
