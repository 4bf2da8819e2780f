#pragma once
// The pose path's last stage: one stylized frame out to every pose output — the monitor's SSE
// `pose` event, OSC, VMC, the recorder (take.bvh, the raw markers) — and the latency figures.
//
// The SSE pose message (docs/architecture.md, "The pose stream"):
//   {"frame": N,                  the source's frame index (a clip's frame, 0-based)
//    "lookahead_ms": L,           the filter's lookahead
//    "stamps": {capture, receipt, synchronised, filtered, solved, sent},   CLOCK_MONOTONIC ns
//    "joints": [[x,y,z], ...],     stretched positions of the non-end joints, skeleton order,
//                                  in the source's units (metres for marker sources)
//    "rotations": [[w,x,y,z], ...]}  each joint's local rotation (the filtered pose), same order
#include <atomic>
#include <string>

#include "firmware-host/daemon/latency_stats.hpp"
#include "firmware-host/daemon/pose_stage.hpp"

namespace toonstage::host {

class MonitorServer;
class OscSender;
class VmcSender;
class Recorder;

struct PoseOutputs {
  const std::atomic<MonitorServer*>* monitor = nullptr;
  OscSender* osc = nullptr;
  VmcSender* vmc = nullptr;
  Recorder* recorder = nullptr;
};

struct PoseLatency {
  LatencyStats* capture_to_sent = nullptr;  // capture → the pose handed to the outputs
  LatencyStats* added = nullptr;            // the same minus the lookahead
  LatencyStats* receipt_added = nullptr;    // the releasing packet's receipt → out
};

// Appends the SSE pose message of `f` to `json` (cleared first).
void write_pose_json(std::string& json, const PipelineFrame& f, const PoseJoints& joints);

class PoseOutputStage final : public PoseStage {
 public:
  PoseOutputStage(const motion::Skeleton& skeleton, double metres_per_unit, PoseOutputs outputs,
                  PoseLatency latency);
  const char* name() const override { return "pose_out"; }
  void push(FramePtr frame, const Emit& emit) override;

  const PoseJoints& joints() const { return joints_; }
  std::uint64_t osc_errors() const { return osc_errors_.load(std::memory_order_relaxed); }
  std::uint64_t vmc_errors() const { return vmc_errors_.load(std::memory_order_relaxed); }

 private:
  const motion::Skeleton& skeleton_;
  double metres_per_unit_;
  PoseOutputs out_;
  PoseLatency latency_;
  PoseJoints joints_;
  std::string json_;  // reused: no allocation per pose
  std::vector<Eigen::Quaterniond> global_;
  Eigen::MatrixX3d positions_m_;  // the joints' stretched positions, metres
  Eigen::MatrixX4d rotations_;    // their global rotations (w x y z)
  std::atomic<std::uint64_t> osc_errors_{0}, vmc_errors_{0};
};

}  // namespace toonstage::host
