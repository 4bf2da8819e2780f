#pragma once
// The live rolling-window pipeline. Bounded drop-oldest queues between threads (nothing blocks a
// driver or an upstream stage):
//
//   devices (StageDevices: marker source, cameras, sync line; the drivers' own threads)
//     ─► ingest queue ─► pose thread: synchronise ─► the pose stages (pose_stage.hpp):
//        solve (markers → a rotation for every joint, or a skeletal source's own pose) ─►
//        stylize (core's SkeletalStylizer: LoG on rotations, FK, Laplacian stretch, lookahead L)
//        ─► pose output (SSE, OSC, VMC, recorder)
//                       └─► surface (skin the stretched skeleton; the cage filter only when
//                           surface.exaggeration is cage) ─► render (toon + JPEG)
//                              ─► toon output: MJPEG, recorder
//   pose thread ─► colour (synchronised camera frames → rho, diffusion–contraction) ─► surface
//
// The pose stages share one thread: together they cost tens of microseconds a frame, and each
// hand-off between threads cost up to milliseconds of scheduling delay (issue 9). The costly
// stages (surface, colour, render, recorder) each have their own thread and queue.
//
// The pose path never waits for a camera: its synchroniser has no cameras and only maps the
// marker clock; the colour branch has its own synchroniser that holds a marker frame until the
// camera frames of that instant are in.
//
// The render branch takes one frame per 1/render.fps of capture time, so the toon view runs at
// the monitor rate while poses run at the marker rate. Every frame carries its stage::Stamps
// (CLOCK_MONOTONIC); per-stage times, capture→sent and the latency added beyond L are kept in
// LatencyStats and exported by status()/metrics().
//
// Live parameters are read from the ParamsStore at a frame boundary by each stage (a version
// counter makes the check one atomic load per frame).
#include <nlohmann/json.hpp>

#include <Eigen/Core>

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/common/error.hpp"
#include "core/motion/skeleton.hpp"
#include "core/stage/frames.hpp"
#include "firmware-host/daemon/bounded_queue.hpp"
#include "firmware-host/daemon/config.hpp"
#include "firmware-host/daemon/latency_stats.hpp"
#include "firmware-host/daemon/params_store.hpp"
#include "firmware-host/daemon/pose_stage.hpp"
#include "firmware-host/daemon/recorder.hpp"

namespace toonstage::host {

class MonitorServer;
class OscSender;
class VmcSender;

struct RenderJob;
using RenderPtr = std::shared_ptr<RenderJob>;

struct PipelineOptions {
  bool realtime = true;          // false: the source runs as fast as the pipeline takes frames
  std::int64_t max_frames = -1;  // the source stops after this many frames (harness)
  bool render = true;            // false: no render branch (pose-only harness)
};

struct DeviceStatus {
  std::string name, kind, backend, state;
  double fps = 0;
  std::uint64_t frames = 0, drops = 0, errors = 0;
};

class Pipeline {
 public:
  Pipeline(const DaemonConfig& config, ParamsStore* params, PipelineOptions options = {});
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  // Outputs (each optional). OSC and the recorder are set before start().
  // The monitor may come after start() (it serves the running pipeline's status).
  void set_monitor(MonitorServer* m) { monitor_.store(m, std::memory_order_release); }
  void set_osc(OscSender* o) { osc_ = o; }
  void set_vmc(VmcSender* v) { vmc_ = v; }
  void set_recorder(Recorder* r) { recorder_ = r; }

  // Builds the performer/skeleton, opens the sources and starts every stage thread.
  Status start();
  // Stops the source, then each stage in order (queued frames are dropped). Idempotent.
  void stop();
  bool running() const { return running_.load(); }
  // True once the source has produced its max_frames and every stage has drained.
  bool finished() const;

  const motion::Skeleton& skeleton() const { return skeleton_; }
  // The joints the pose messages carry (the non-end joints of skeleton()): names and parents.
  std::vector<std::string> joint_names() const;
  const PoseJoints& pose_joints() const;
  TakeSetup take_setup() const;
  std::string skeleton_json() const;
  // The operator's joint edits (paper §5): `body` {"joint", "offset" | "target": [x, y, z] in
  // the pose stream's units, optional "frames": [first, last], "weight"}; applied from the next
  // frame. kInvalidArgument naming the field for a bad one.
  Status add_edit(const nlohmann::json& body, nlohmann::json* out);
  void clear_edits();
  // Every edit in effect (the file's, then the operator's): JSON, and as an edits file that
  // `toonstage stretch --edits` reads.
  nlohmann::json edits_json() const;
  std::string edits_yaml() const;

  nlohmann::json status() const;
  std::string metrics() const;  // Prometheus text
  stage::Nanos last_output_ns() const { return last_output_ns_.load(); }
  // The name of a running stage thread that has not turned its loop for `limit` ns (wedged),
  // or "" when every one is alive. Input need not flow: an idle thread still turns.
  std::string stalled_thread(stage::Nanos limit) const;
  std::uint64_t poses_out() const { return poses_out_.load(); }
  std::uint64_t toon_frames_out() const { return toon_out_.load(); }
  // The newest toon frame (JPEG), or null.
  std::shared_ptr<const std::string> latest_jpeg() const;
  double lookahead_s() const { return lookahead_s_.load(); }
  std::uint64_t total_drops() const;

  // Names of the timed stages, in pipeline order.
  static const std::vector<std::string>& stage_names();
  LatencySummary stage_summary(const std::string& name) const;

 private:
  struct Impl;
  void run_pose();
  void run_colour();
  void run_surface();
  void run_surface_capture();
  void run_render();
  void run_toon_output();
  void time_stage(const std::string& name, stage::Nanos t0, stage::Nanos t1);

  DaemonConfig config_;
  ParamsStore* params_;
  PipelineOptions options_;
  std::atomic<MonitorServer*> monitor_{nullptr};
  OscSender* osc_ = nullptr;
  VmcSender* vmc_ = nullptr;
  Recorder* recorder_ = nullptr;
  std::unique_ptr<Impl> impl_;
  motion::Skeleton skeleton_;
  std::atomic<bool> running_{false};
  std::atomic<bool> stopping_{false};
  std::atomic<stage::Nanos> last_output_ns_{0};
  std::atomic<std::uint64_t> poses_out_{0}, toon_out_{0};
  std::atomic<double> lookahead_s_{0};
  std::vector<std::thread> threads_;
};

}  // namespace toonstage::host
