#pragma once
// Assembles stage::StageFrames from marker frames and camera frames. Pure logic, fed by calls
// from one thread (the daemon's ingest thread drains the drivers' queues into it, so no driver
// thread ever waits on it); time comes in as arguments, so tests drive it with plain data.
//
// - Every device clock is fitted to the host clock (ClockFit: offset + drift) from its
//   (device timestamp, host arrival) pairs; capture times are compared in the host clock.
// - A camera frame goes to the marker frame with the same trigger counter when both carry one,
//   else to the pending marker frame nearest in capture time within `match_tolerance_ns`.
// - A marker frame is emitted, in order, once every camera has shown a frame captured after it
//   (nothing more can match), or once it has waited `max_wait_ns` of host time.
// - Counted, never hidden: marker/camera drops (counter gaps), duplicates, late frames (arrived
//   after their slot was emitted), camera frames that matched nothing, overflow of the bounds.
#include <cstdint>
#include <deque>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/stage/clock_fit.hpp"
#include "core/stage/frames.hpp"

namespace toonstage::stage {

// How a device's timestamps relate to the host clock. A fixed transport latency cannot be seen
// from arrival times (the fit finds the least-delayed arrival, not the exposure), so it is given.
struct DeviceClock {
  bool host_clock = false;  // timestamps already CLOCK_MONOTONIC (V4L2, the sim): no fit
  Nanos latency_ns = 0;     // exposure -> least-delayed arrival; subtracted from fitted times
};

struct SynchroniserOptions {
  std::vector<std::string> cameras;        // camera ids; StageFrame::cameras follows this order
  std::vector<DeviceClock> camera_clocks;  // per camera (missing entries: defaults)
  DeviceClock marker_clock;
  Nanos match_tolerance_ns = 10'000'000;  // |camera capture - marker capture| to match by time
  Nanos max_wait_ns = 60'000'000;         // longest a marker frame waits for camera frames
  std::size_t max_pending = 256;          // marker frames held at most (oldest emitted first)
  std::size_t max_camera_buffer = 16;     // unmatched camera frames held per camera
  std::size_t clock_window = 512;         // ClockFit window, samples
};

class Synchroniser {
 public:
  struct CameraStats {
    std::uint64_t frames = 0, matched_by_trigger = 0, matched_by_time = 0, unmatched = 0, drops = 0,
                  duplicates = 0, late = 0;
  };
  struct Stats {
    std::uint64_t stage_frames = 0;
    std::uint64_t marker_frames = 0, marker_drops = 0, marker_duplicates = 0, marker_late = 0;
    std::uint64_t marker_restarts = 0;  // the device's frame counter started over (a replug)
    std::uint64_t overflow = 0;         // marker frames emitted early because max_pending was hit
    std::uint64_t unknown_camera = 0;   // frames from a camera not in the options
    std::uint64_t sync_pulses = 0;
    std::vector<CameraStats> cameras;
  };

  explicit Synchroniser(SynchroniserOptions options);

  void push_markers(std::shared_ptr<const MarkerFrame> frame);
  void push_camera(std::shared_ptr<const CameraFrame> frame);
  // Sync edges: a trigger count then has an exact host time for frames that carry it.
  void push_sync(const SyncPulse& pulse);
  // Stage frames ready at host time `now`, in capture order.
  std::vector<StageFrame> poll(Nanos now);
  // Everything still pending (end of stream).
  std::vector<StageFrame> flush(Nanos now);

  const Stats& stats() const { return stats_; }
  const ClockFit& marker_clock() const { return marker_clock_; }
  const ClockFit& camera_clock(std::size_t i) const { return cameras_[i].clock; }
  std::size_t pending() const { return pending_.size(); }

 private:
  // A marker frame further behind the newest than this is a counter restart, not a reorder.
  static constexpr std::uint64_t kReorderWindow = 64;
  struct Pending {
    StageFrame frame;
    Nanos receipt = 0;
    std::optional<std::uint64_t> trigger;
  };
  struct CameraState {
    ClockFit clock;
    std::deque<std::pair<Nanos, std::shared_ptr<const CameraFrame>>> buffer;  // unmatched
    Nanos newest_capture = std::numeric_limits<Nanos>::min();
    bool started = false;
    std::uint64_t last_sequence = 0;
    DeviceClock device;
  };
  Nanos camera_capture(std::size_t cam, const CameraFrame& f);
  Nanos marker_capture(const MarkerFrame& f);
  bool try_attach(std::size_t cam, Nanos capture, const std::shared_ptr<const CameraFrame>& f);
  void emit_front(Nanos now, std::vector<StageFrame>& out);

  SynchroniserOptions options_;
  Stats stats_;
  ClockFit marker_clock_;
  std::vector<CameraState> cameras_;
  std::map<std::string, std::size_t> camera_index_;
  std::deque<Pending> pending_;            // ordered by marker sequence
  std::vector<StageFrame> restarted_;      // emitted at a counter restart, handed out by poll()
  std::map<std::uint64_t, Nanos> pulses_;  // trigger count -> edge time (bounded)
  bool markers_started_ = false;
  std::uint64_t last_marker_sequence_ = 0;  // highest seen
  bool emitted_any_ = false;
  std::uint64_t last_emitted_sequence_ = 0;
  Nanos last_emitted_capture_ = std::numeric_limits<Nanos>::min();
  std::uint64_t next_index_ = 0;
};

}  // namespace toonstage::stage
