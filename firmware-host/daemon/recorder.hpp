#pragma once
// Takes: the recorder journals what the pipeline emits (poses of the stretched skeleton, raw
// markers, toon JPEGs) on its own thread, fsyncs every flush interval, and on stop turns the
// journal into the take's files:
//   take.bvh      the cartoonised motion, stretched skeleton (position channels, OFFSET 0)
//   markers.c3d   the raw markers
//   toon.avi      toon frames as MJPEG-in-AVI (or toon/NNNNNN.png, or none)
//   take.json     config, versions, counts, timing, whether it was recovered
// A take interrupted by SIGKILL keeps its journal; finalise_take() (`toonstage recover DIR`)
// completes it up to the last intact record.
#include <nlohmann/json.hpp>

#include <atomic>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/common/error.hpp"
#include "core/motion/skeleton.hpp"
#include "core/stage/frames.hpp"
#include "firmware-host/daemon/bounded_queue.hpp"
#include "firmware-host/daemon/journal.hpp"

namespace toonstage::host {

struct RecordItem {
  RecordType type = RecordType::kPose;
  std::uint64_t index = 0;
  stage::Nanos capture_ns = 0;
  std::vector<double> channels;                       // kPose
  std::shared_ptr<const stage::MarkerFrame> markers;  // kMarkers
  std::shared_ptr<const std::string> jpeg;            // kToon
};
using RecordItemPtr = std::shared_ptr<const RecordItem>;

struct TakeSetup {
  motion::Skeleton skeleton;  // the take skeleton (channels the kPose records carry)
  double frame_time = 1.0 / 120.0;
  std::vector<std::string> marker_labels;
  double marker_rate_hz = 120.0;
  double video_fps = 30.0;
  nlohmann::json meta = nlohmann::json::object();  // config, versions, parameters
};

struct FinaliseOptions {
  std::string video = "avi";  // avi | png | none
  bool markers = true;
};

// Turns DIR/journal.tsj into the take's files (see above); the journal is removed once they
// are written. `summary` gets what take.json says. Throws nothing: errors are a Status.
Status finalise_take(const std::filesystem::path& take_dir, const FinaliseOptions& options,
                     nlohmann::json* summary);
// One line of what a finalised take holds: frames and duration, then the toon and marker
// frames the journal held and how many of each were written (and where), e.g.
// "75 frames (0.62 s); toon frames: 75 in the journal, 0 written (video none); ...".
std::string describe_finalised(const nlohmann::json& summary);

struct RecorderOptions {
  std::filesystem::path directory;
  FinaliseOptions finalise;
  int flush_interval_ms = 1000;
  double max_seconds = 3600;
  std::size_t queue_frames = 1024;  // between the pipeline and the recorder thread
};

class Recorder {
 public:
  explicit Recorder(RecorderOptions options);
  ~Recorder();

  // `name` "" picks take-YYYYmmdd-HHMMSS. kBusy when a take is running, kInvalidArgument for an
  // unsafe name, kBusy if the folder exists.
  Status start(const std::string& name, const TakeSetup& setup, nlohmann::json* info);
  // Drains the queue, closes the journal, finalises. kNotFound when nothing is recording.
  Status stop(nlohmann::json* summary);
  // Non-blocking; dropped (and counted) when the recorder's queue is full.
  void submit(RecordItemPtr item);
  // Stops a take that reached max_seconds or whose writes failed (call now and then).
  void poll();

  bool recording() const { return recording_.load(); }
  nlohmann::json status() const;
  nlohmann::json list() const;  // takes in the directory, finished or not
  const std::filesystem::path& directory() const { return options_.directory; }

 private:
  void run(std::shared_ptr<BoundedQueue<RecordItemPtr>> queue);

  RecorderOptions options_;
  mutable std::mutex mutex_;  // guards the fields below
  std::shared_ptr<BoundedQueue<RecordItemPtr>> queue_;
  std::thread thread_;
  std::filesystem::path take_dir_;
  std::string take_name_;
  stage::Nanos started_ns_ = 0;
  JournalWriter journal_;  // used by the recorder thread only while a take runs
  std::atomic<bool> recording_{false};
  std::atomic<bool> expired_{false};
  std::atomic<std::uint64_t> poses_{0}, marker_frames_{0}, toon_frames_{0}, write_errors_{0};
  std::string last_error_;
  nlohmann::json last_summary_;
};

}  // namespace toonstage::host
