#pragma once
// "surface-playback": a folder of OBJ/PLY frames (one connectivity, sorted by name, as
// `toonstage skin` and `toonstage cage-filter` write them) played as a captured dense surface at
// its rate: `rate_hz`, else the folder's sequence.json (`rate_hz`), else an error. Frames are
// read as they are due (a 20k-vertex OBJ parses in ~10 ms), not held in memory; a frame that
// fails to read is reported (file and line) and skipped, the stream goes on.
#include <atomic>
#include <filesystem>
#include <memory>

#include "drivers/common/playback_thread.hpp"
#include "drivers/surfaces/surface_source.hpp"

namespace toonstage::surface {
class MeshSequenceReader;
}

namespace toonstage::drivers {

struct SurfacePlaybackOptions {
  std::string id = "surface";
  std::filesystem::path folder;
  double rate_hz = 0.0;          // 0: the folder's sequence.json
  double metres_per_unit = 1.0;  // of the meshes
  bool realtime = true;
  bool loop = true;
};

// The rate a sequence folder declares in its sequence.json, or 0 when it has none. Throws Error
// naming the file when it is there but unreadable or has no positive `rate_hz`.
double sequence_rate_hz(const std::filesystem::path& folder);

class SurfacePlayback final : public SurfaceSource {
 public:
  explicit SurfacePlayback(SurfacePlaybackOptions options);
  ~SurfacePlayback() override;
  const std::string& id() const override { return options_.id; }
  Status open() override;
  Status start(SurfaceCallback on_frame) override;
  void stop() override;
  void close() override;
  Health health() const override { return health_.snapshot(); }
  DeviceInfo info() const override;
  const Eigen::MatrixXi& faces() const override { return faces_; }
  double rate_hz() const override { return rate_; }
  double metres_per_unit() const override { return options_.metres_per_unit; }
  bool finished() const override { return finished_.load(); }
  int frame_count() const { return frames_; }

 private:
  void run();
  SurfacePlaybackOptions options_;
  std::unique_ptr<surface::MeshSequenceReader> reader_;
  Eigen::MatrixXi faces_;
  double rate_ = 0.0;
  int frames_ = 0;
  HealthTracker health_;
  SurfaceCallback on_frame_;
  PlaybackThread thread_;
  std::atomic<bool> finished_{false};
};

}  // namespace toonstage::drivers
