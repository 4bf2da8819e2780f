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
  // Progress and interruption (the daemon's finisher thread); both optional.
  const std::atomic<bool>* cancel = nullptr;       // stop early, keep the journal
  std::atomic<std::uint64_t>* position = nullptr;  // journal bytes read so far
  std::atomic<std::uint64_t>* total = nullptr;     // the journal's size
};

// Turns DIR/journal.tsj into the take's files (see above). Holds the journal's lock (kBusy
// while a daemon records the take). Every write, rename and fsync is checked; the files and the
// folder are fsynced before the journal is removed, and the journal is kept when a file failed
// (the .part files are removed), when finishing was cancelled, or when its intact records end
// before the end of the file (take.json then says `journal_kept`). `summary` gets what
// take.json says. Throws nothing: errors are a Status.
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
  ~Recorder();  // shutdown(): journals stay for `toonstage recover`

  // `name` "" picks take-YYYYmmdd-HHMMSS. kBusy when a take is recording (one may be
  // finishing), kInvalidArgument for an unsafe name, kBusy if the folder exists.
  Status start(const std::string& name, const TakeSetup& setup, nlohmann::json* info);
  // Ends the recording and returns at once: the writer thread drains its queue and closes the
  // journal, a finisher thread turns it into the take's files (status() shows it `finishing`
  // with its progress, then `last_take`). `summary` gets {take, path, state: "finishing"}.
  // kNotFound when nothing is recording.
  Status stop(nlohmann::json* summary);
  // Waits until no take is finishing; the last finished take's Status and summary.
  Status wait_finished(nlohmann::json* summary = nullptr);
  // SIGTERM: ends a recording take's journal (End record, fdatasync, close) and interrupts any
  // finish in progress, leaving the journals for `toonstage recover`. Returns once the threads
  // have ended (the writer's queue drain, at most queue_frames records).
  void shutdown();
  // Non-blocking; dropped (and counted) when the recorder's queue is full.
  void submit(RecordItemPtr item);
  // Stops a take that reached max_seconds or whose writes failed (call now and then).
  void poll();

  bool recording() const { return recording_.load(); }
  bool finishing() const;
  nlohmann::json status() const;
  nlohmann::json list() const;  // takes in the directory, finished or not
  const std::filesystem::path& directory() const { return options_.directory; }

 private:
  struct Take;
  void run(Take* take);
  void reap_locked();  // joins finisher threads that are done; mutex_ held

  RecorderOptions options_;
  mutable std::mutex mutex_;                      // guards the fields below
  std::shared_ptr<Take> live_;                    // the recording take
  std::vector<std::shared_ptr<Take>> finishing_;  // stopped, being finished
  std::atomic<bool> recording_{false};
  std::string last_error_;
  nlohmann::json last_summary_;
  Status last_result_;
};

}  // namespace toonstage::host
