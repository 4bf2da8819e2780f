#include "firmware-host/daemon/pipeline.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <pthread.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <limits>
#include <optional>
#include <sstream>

#include "core/appearance/camera.hpp"
#include "core/appearance/depth_raster.hpp"
#include "core/appearance/diffusion_contraction.hpp"
#include "core/appearance/projective_colour.hpp"
#include "core/common/log.hpp"
#include "core/common/thread_priority.hpp"
#include "core/render/toon_map.hpp"
#include "core/render/toon_renderer.hpp"
#include "core/stage/synchroniser.hpp"
#include "core/surface/cage.hpp"
#include "core/surface/cage_filter.hpp"
#include "core/surface/cage_weights.hpp"
#include "core/surface/character_fit.hpp"
#include "core/surface/harmonic_coordinates.hpp"
#include "core/surface/joint_map.hpp"
#include "core/surface/mesh.hpp"
#include "core/surface/mesh_io.hpp"
#include "core/surface/position_retarget.hpp"
#include "core/surface/skinning.hpp"
#include "firmware-host/daemon/camera_overlay.hpp"
#include "firmware-host/daemon/monitor_server.hpp"
#include "firmware-host/daemon/pose_output_stage.hpp"
#include "firmware-host/daemon/pose_solve_stage.hpp"
#include "firmware-host/daemon/stage_devices.hpp"
#include "firmware-host/daemon/stylize_stage.hpp"
#include "sim/performer/performer.hpp"

namespace toonstage::host {

using namespace std::chrono_literals;
using stage::monotonic_now_ns;
using stage::Nanos;

// What the render branch needs of a frame (a copy, so the pose path never waits for it).
struct RenderJob {
  std::uint64_t index = 0;
  stage::Stamps stamps;
  // The skeleton the figure is skinned from, metres, pose-skeleton order: the stylized
  // (stretched) joints, or the captured ones under the cage filter (the LoG runs once).
  Eigen::MatrixX3d joints;
  Eigen::Matrix3d root_rotation = Eigen::Matrix3d::Identity();
  surface::TriMesh mesh;  // skinned (and cage-filtered)
  std::shared_ptr<const std::string> jpeg;
  double lookahead_s = 0;
  // render.view: CAMERA — the camera image's time − this frame's capture time (ms); NaN: no
  // camera image behind the figure (the front view, or none of that camera yet).
  double view_offset_ms = std::numeric_limits<double>::quiet_NaN();
};

// What arrives from the drivers' threads: one of the three.
struct IngestItem {
  std::shared_ptr<const stage::MarkerFrame> markers;
  std::shared_ptr<const stage::CameraFrame> camera;
  std::optional<stage::SyncPulse> sync;
};

// One synchronised instant for the colour branch: the captured (unfiltered) pose and the camera
// frames that matched it.
struct ColourJob {
  Eigen::MatrixX3d positions;
  Eigen::Matrix3d root_rotation = Eigen::Matrix3d::Identity();
  std::vector<std::shared_ptr<const stage::CameraFrame>> cameras;
};

namespace {

const std::vector<std::string> kStages = {"solve",  "stylize", "pose_out", "surface",
                                          "colour", "render",  "encode",   "toon_out"};

// The cage filter's parameters from the live ones (the LoG of §4.1 on handle trajectories).
filter::CartoonFilterParams cage_filter_params(const LiveParams& p) {
  return stretch_params(p, {}).filter;
}

render::ToonMap toon_map_of(const LiveParams& p) {
  std::vector<std::array<int, 3>> rgb;
  for (const auto& c : p.toon_map) {
    const unsigned long v = std::stoul(c.substr(1), nullptr, 16);
    rgb.push_back({static_cast<int>((v >> 16) & 255), static_cast<int>((v >> 8) & 255),
                   static_cast<int>(v & 255)});
  }
  return render::make_toon_map(rgb, "config");
}

// The render jobs inside the cage filter's rolling window, paired with the frames it emits.
class CageWindow {
 public:
  explicit CageWindow(surface::CageFilter& filter) : filter_(filter) {}
  // Pushes a job and its surface; returns the job whose filtered surface is now in `out`, or
  // null. Jobs the filter skipped (a shorter window after a parameter change) leave the window.
  RenderPtr push(RenderPtr job, const Eigen::MatrixXd& V, Eigen::MatrixXd& out) {
    pending_.push_back(std::move(job));
    ++pushed_;
    if (!filter_.push(V, out)) return nullptr;
    const std::int64_t k = filter_.output_frame();
    while (!pending_.empty() && pushed_ - static_cast<std::int64_t>(pending_.size()) < k)
      pending_.pop_front();
    if (pending_.empty()) return nullptr;
    RenderPtr done = std::move(pending_.front());
    pending_.pop_front();
    return done;
  }

 private:
  surface::CageFilter& filter_;
  std::deque<RenderPtr> pending_;
  std::int64_t pushed_ = 0;
};

// One frame per monitor period, and only when the renderer is idle: a slow render lowers the toon
// frame rate (counted as deferred) instead of queueing frames to drop later.
class RenderGate {
 public:
  RenderGate(double fps, double source_rate, std::atomic<std::uint64_t>& deferred)
      : period_(static_cast<Nanos>(1e9 / std::max(1.0, std::min(fps, source_rate)))),
        deferred_(deferred) {}
  bool takes(Nanos capture, const BoundedQueue<RenderPtr>& render_queue) {
    if (capture < next_) return false;
    if (render_queue.counters().depth > 0) {
      deferred_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    next_ = std::max(next_ + period_, capture - period_);
    return true;
  }

 private:
  Nanos period_, next_ = 0;
  std::atomic<std::uint64_t>& deferred_;
};

// A stage thread's last loop turn (CLOCK_MONOTONIC), and whether it has ended.
struct Heartbeat {
  const char* name = "";
  std::atomic<Nanos> at{0};
  std::atomic<bool> done{false};
};

// Marks a stage thread alive from its start to its end (its loop stores the turns).
struct Beat {
  Heartbeat& h;
  Beat(Heartbeat& heartbeat, const char* name) : h(heartbeat) {
    h.name = name;
    h.done.store(false);
    h.at.store(monotonic_now_ns());
  }
  ~Beat() { h.done.store(true); }
  Beat(const Beat&) = delete;
  Beat& operator=(const Beat&) = delete;
};

// Harness and end-of-stream only: waits for room instead of dropping (the live path never
// waits, it drops the oldest and counts).
template <typename Q, typename T>
void push_waiting(Q& q, T item, const std::atomic<bool>& stopping) {
  while (!stopping && q.counters().depth >= q.counters().capacity)
    std::this_thread::sleep_for(100us);
  q.push(std::move(item));
}

}  // namespace

struct Pipeline::Impl {
  Impl(std::size_t depth, std::size_t cameras)
      : q_ingest(depth * 16),
        q_cameras(4 * cameras + 4),  // a few trigger edges' worth of every camera
        q_surface(depth),
        q_render(2),
        q_toon(depth),
        q_colour(2) {}
  BoundedQueue<IngestItem> q_ingest;  // marker frames and sync edges (small, never waits)
  // Camera frames (large: an image each), for the colour branch only: a short queue, so what a
  // busy moment leaves behind is a few images, not hundreds of megabytes.
  BoundedQueue<std::shared_ptr<const stage::CameraFrame>> q_cameras;
  BoundedQueue<RenderPtr> q_surface, q_render, q_toon;
  BoundedQueue<std::shared_ptr<ColourJob>> q_colour;
  // A dense surface source's frames (surface.source), for ts-surface's capture mode.
  BoundedQueue<std::shared_ptr<const drivers::SurfaceFrame>> q_capture{8};
  bool surface_capture = false;  // a surface source drives the toon view
  std::map<std::string, std::unique_ptr<LatencyStats>> stage_stats;
  LatencyStats capture_to_sent{4096}, added_latency{4096}, toon_capture_to_sent{1024};
  // From the marker packet's host receipt to the pose sent, minus L: what the daemon itself adds
  // (added_latency also holds the device-to-host transport, from the device's capture time).
  LatencyStats receipt_added{4096};
  std::unique_ptr<StageDevices> devices;
  double rate_hz = 120.0;
  // The pose path's stages, in order (pose_stage.hpp), run on ts-pose.
  std::unique_ptr<PoseSolveStage> solve;
  std::unique_ptr<StylizeStage> stylize;
  std::unique_ptr<PoseOutputStage> pose_out;
  double metres_per_unit = 1.0;  // of the pose skeleton
  // The template character (skinning, colour, render) and how the pose joints map onto it: the
  // procedural performer or a character file (the name is the performer's, from before files).
  surface::Character performer;
  surface::TriMesh cage;  // character.cage for surface.exaggeration: cage; empty = humanoid
  std::unique_ptr<surface::PositionRetarget> retarget;
  mutable std::mutex character_mutex;
  nlohmann::json character_status = nlohmann::json::object();  // /api/status "character"
  bool cage_exaggeration = false;  // surface.exaggeration: cage (the figure from captured joints)
  // render.view: CAMERA — the figure over that camera's image of its instant (null: front view).
  std::unique_ptr<CameraOverlay> overlay;
  PoseJoints joints;  // what the pose messages carry (non-end joints)
  // Ingest health.
  std::atomic<std::uint64_t> marker_frames{0}, camera_frames{0}, sync_pulses{0};
  std::atomic<std::uint64_t> colour_frames{0}, colour_errors{0}, colour_deferred{0};
  std::atomic<std::uint64_t> render_errors{0}, render_deferred{0};
  std::atomic<std::uint64_t> sync_stage_frames{0}, sync_frames_with_cameras{0};
  mutable std::mutex jpeg_mutex;
  std::shared_ptr<const std::string> latest_jpeg;
  // rho (paper §4.2) after diffusion-contraction, published by the colour thread.
  mutable std::mutex rho_mutex;
  std::shared_ptr<const Eigen::MatrixXf> rho;
  std::string renderer_name = "none";
  // Each stage thread's last loop turn: the watchdog is fed while every running thread turns,
  // whether or not input flows (a wedged thread stops it, no input does not).
  std::array<Heartbeat, 5> heartbeats;
  std::atomic<int> finished_threads{0};
  int thread_count = 0;
  // The render thread's EGL set-up takes ~1 s on llvmpipe; the devices start after it so that
  // the start-up never shows up as dropped frames.
  std::mutex ready_mutex;
  std::condition_variable ready_cv;
  bool render_ready = false;
};

Pipeline::Pipeline(const DaemonConfig& config, ParamsStore* params, PipelineOptions options)
    : config_(config),
      params_(params),
      options_(options),
      impl_(std::make_unique<Impl>(static_cast<std::size_t>(config.pipeline.queue_depth),
                                   config.cameras.size())) {
  for (const auto& s : kStages) impl_->stage_stats[s] = std::make_unique<LatencyStats>(4096);
}

Pipeline::~Pipeline() {
  stop();
}

const std::vector<std::string>& Pipeline::stage_names() {
  return kStages;
}

void Pipeline::time_stage(const std::string& name, Nanos t0, Nanos t1) {
  impl_->stage_stats.at(name)->add(t1 - t0);
}

LatencySummary Pipeline::stage_summary(const std::string& name) const {
  if (name == "capture_to_sent") return impl_->capture_to_sent.summary();
  if (name == "added_latency") return impl_->added_latency.summary();
  if (name == "receipt_added_latency") return impl_->receipt_added.summary();
  if (name == "toon_capture_to_sent") return impl_->toon_capture_to_sent.summary();
  return impl_->stage_stats.at(name)->summary();
}

std::vector<std::string> Pipeline::joint_names() const {
  return impl_->joints.names;
}

const PoseJoints& Pipeline::pose_joints() const {
  return impl_->joints;
}

namespace {

// The template character of the config (character.*): the procedural performer, or a mesh file
// fitted to the pose skeleton and mapped onto it (core/surface/character_fit.hpp, the same code
// as `toonstage skin` and `render`). Throws with the file and what is wrong.
struct TemplateCharacter {
  surface::Character character;
  surface::TriMesh cage;
  std::vector<std::string> source_names;  // per pose joint: the rig joint it drives, or ""
  nlohmann::json status;
};

std::filesystem::path cache_directory(const DaemonConfig& c) {
  if (!c.cache_directory.empty()) return c.resolve(c.cache_directory);
  if (const char* d = std::getenv("CACHE_DIRECTORY"); d && *d) return d;  // systemd's
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
    return std::filesystem::path(x) / "toonstage";
  if (const char* h = std::getenv("HOME"); h && *h)
    return std::filesystem::path(h) / ".cache" / "toonstage";
  return {};
}

TemplateCharacter load_template_character(const DaemonConfig& config, const motion::Skeleton& pose,
                                          double metres_per_unit) {
  TemplateCharacter t;
  const auto& k = config.character;
  std::vector<std::string> names;
  for (const auto& j : pose.joints()) names.push_back(j.name);
  auto logger = log::get("pipeline");
  surface::JointMap map;
  surface::FittedCharacter fitted;  // the file's fit (identity for the performer: metres already)
  if (!k.joint_map_inline.empty()) {
    map.source = config.file.string();  // the lines are the config's
    for (const auto& p : k.joint_map_inline) {
      map.pairs.emplace_back(p.from, p.to);
      map.lines.push_back(p.line);
    }
  } else if (surface::is_builtin_joint_map(k.joint_map)) {
    map = surface::builtin_joint_map(k.joint_map);
  } else {
    map = surface::read_joint_map(config.resolve(k.joint_map));
  }
  if (k.file.empty()) {
    sim::Performer p = sim::make_performer(performer_options(config));
    t.character.mesh = std::move(p.mesh);
    t.character.skeleton = std::move(p.skeleton);
    t.character.weights = std::move(p.weights);
    t.status = {{"source", "performer"}, {"skin", "procedural"}};
  } else {
    const auto file = config.resolve(k.file);
    surface::CharacterFitOptions fo;
    fo.scale = k.scale;
    fo.up_axis = k.up_axis;
    fo.facing = k.facing;
    fo.group = k.group;
    fo.heat.heat = k.heat;
    fo.cache_dir = cache_directory(config);
    int last_tenth = -1;
    auto fit = surface::fit_character(
        file, pose, metres_per_unit, fo, [&](double f, const std::string& what) {
          // The log says each step once (the heat weights of a 20k-vertex mesh take seconds).
          if (static_cast<int>(f * 10) == last_tenth) return;
          last_tenth = static_cast<int>(f * 10);
          logger->info("character {}: {:.0f}% {}", file.string(), 100 * f, what);
        });
    const std::string skin = fit.skin_from_file       ? "file"
                             : fit.weights_from_cache ? "heat weights (cached)"
                                                      : "heat weights";
    t.status = {{"source", "file"},
                {"file", file.string()},
                {"skin", skin},
                {"scale", fit.scale},
                {"up_axis", fit.up_axis},
                {"facing", fit.facing},
                {"read_seconds", fit.read_seconds},
                {"fit_seconds", fit.fit_seconds},
                {"bind_seconds", fit.bind_seconds},
                {"cache_directory", fo.cache_dir.string()}};
    t.character = std::move(fit.character);
    fitted = std::move(fit);
  }
  // The cage filter's cage, when not the humanoid one fitted in ts-surface.
  if (k.cage == "box") {
    const auto b = surface::bounds(t.character.mesh.V);
    t.cage = surface::make_box_cage(t.character.mesh.V, 0.02 * (b.row(1) - b.row(0)).maxCoeff(),
                                    {4, 8, 3});
  } else if (k.cage != "humanoid") {
    t.cage = surface::to_fitted_frame(surface::read_mesh(config.resolve(k.cage)), fitted);
  }
  const std::string rig_source = k.file.empty() ? "the procedural performer" : k.file;
  const surface::JointBinding b =
      surface::bind_joints(map, names, t.character.skeleton, rig_source);
  t.source_names = b.pose_as_rig_names;
  t.status["vertices"] = t.character.mesh.vertex_count();
  t.status["rig_joints"] = t.character.skeleton.size();
  t.status["joints_driven"] = b.mapped;
  t.status["joints_following_parent"] = b.unmapped.size();
  return t;
}

}  // namespace

Status Pipeline::start() {
  auto logger = log::get("pipeline");
  if (running_) return {Status::Code::kBusy, "pipeline already running"};
  // The devices, through the drivers' factory. Before any device or stage thread starts: the
  // latency-critical ones read the priority as they start (hub-rx, ts-pose, the SSE writer).
  set_latency_critical_priority(config_.pipeline.realtime_priority);
  StageDevices::Options dopt;
  dopt.realtime = options_.realtime;
  dopt.cameras = options_.render;  // cameras only feed the colour of the render branch
  dopt.max_frames = options_.max_frames > 0 ? static_cast<std::uint64_t>(options_.max_frames) : 0;
  impl_->devices = std::make_unique<StageDevices>(config_, dopt);
  if (Status s = impl_->devices->open(); !s) {
    impl_->devices.reset();
    return s;
  }
  auto refuse = [&](Status::Code code, const std::string& what) {
    impl_->devices->stop();
    impl_->devices.reset();
    return Status{code, what};
  };
  // The pose path: the source's poses (or the marker set's solve), the stylizer, the outputs.
  const drivers::SkeletalStream* skeletal = impl_->devices->skeletal();
  impl_->rate_hz = skeletal ? skeletal->rate_hz : impl_->devices->marker_rate_hz();
  std::vector<stretch::JointEdit> edits;
  try {
    impl_->solve =
        std::make_unique<PoseSolveStage>(config_, skeletal, impl_->devices->marker_labels());
    if (!config_.stretch.edits.empty())
      edits = stretch::load_edits(config_.resolve(config_.stretch.edits));
    impl_->stylize = std::make_unique<StylizeStage>(impl_->solve->skeleton(), impl_->rate_hz,
                                                    *params_, std::move(edits));
  } catch (const ConfigError& e) {
    return refuse(Status::Code::kInvalidArgument, std::string("stretch.edits: ") + e.what());
  } catch (const std::exception& e) {
    return refuse(Status::Code::kInvalidArgument, e.what());
  }
  skeleton_ = impl_->solve->skeleton();
  impl_->metres_per_unit = impl_->solve->metres_per_unit();
  impl_->pose_out = std::make_unique<PoseOutputStage>(
      skeleton_, impl_->metres_per_unit, PoseOutputs{&monitor_, osc_, vmc_, recorder_},
      PoseLatency{&impl_->capture_to_sent, &impl_->added_latency, &impl_->receipt_added});
  impl_->joints = impl_->pose_out->joints();
  impl_->cage_exaggeration = config_.surface.exaggeration == "cage";
  impl_->surface_capture = impl_->devices->surface_source() != nullptr;

  // The template character: the procedural performer or character.file (skinning, colour and
  // render). One that cannot be used turns the toon figure off; poses, OSC and takes still flow.
  if (options_.render) {
    nlohmann::json cs;
    try {
      TemplateCharacter t = load_template_character(config_, skeleton_, impl_->metres_per_unit);
      impl_->performer = std::move(t.character);
      impl_->cage = std::move(t.cage);
      impl_->retarget =
          std::make_unique<surface::PositionRetarget>(impl_->performer.skeleton, t.source_names);
      cs = std::move(t.status);
      cs["state"] = "ready";
      logger->info("character: {} ({} vertices, skin: {}), {} of {} rig joints driven by the pose",
                   cs.value("file", std::string("the procedural performer")),
                   cs["vertices"].get<int>(), cs["skin"].get<std::string>(),
                   cs["joints_driven"].get<int>(), cs["rig_joints"].get<int>());
    } catch (const std::exception& e) {
      cs = {{"state", "off"},
            {"source", config_.character.file.empty() ? "performer" : "file"},
            {"error", e.what()}};
      if (!config_.character.file.empty()) cs["file"] = config_.resolve(config_.character.file);
      logger->error("no toon figure (the poses go on): {}", e.what());
      options_.render = false;
    }
    std::lock_guard lock(impl_->character_mutex);
    impl_->character_status = std::move(cs);
  }
  if (options_.render && config_.render.view != "front") {
    // The config reader checked that the name is one of the cameras'.
    const auto& ids = impl_->devices->camera_ids();
    const auto it = std::find(ids.begin(), ids.end(), config_.render.view);
    const auto k = static_cast<std::size_t>(it - ids.begin());
    const auto& models = impl_->devices->camera_models();
    if (it == ids.end() || k >= models.size() || !models[k]) {
      logger->warn(
          "render.view: camera '{}' has no calibration (cameras[].calibration); the toon view "
          "stays the front view",
          config_.render.view);
    } else {
      try {
        // Simulated and V4L2 cameras stamp CLOCK_MONOTONIC; a GigE camera has its own clock.
        impl_->overlay =
            std::make_unique<CameraOverlay>(*models[k], config_.cameras[k].backend != "aravis");
        logger->info("render.view: the toon figure over camera '{}' ({}x{})", config_.render.view,
                     models[k]->width, models[k]->height);
      } catch (const std::exception& e) {
        logger->warn("render.view: camera '{}': {}; the toon view stays the front view",
                     config_.render.view, e.what());
      }
    }
  }
  logger->info(
      "stage '{}': {} at {} Hz -> {} joints ({}), lookahead {} frames, template {} vertices, {} "
      "cameras",
      config_.stage_name, config_.markers.backend, impl_->rate_hz, skeleton_.size(),
      skeletal ? std::string("the source's skeleton")
               : "marker set " + impl_->solve->marker_set().name,
      impl_->stylize->lookahead_frames(), impl_->performer.mesh.vertex_count(),
      impl_->devices->camera_ids().size());

  stopping_ = false;
  running_ = true;
  impl_->finished_threads = 0;
  if (options_.render) {
    threads_.emplace_back([this] { run_render(); });
    std::unique_lock lock(impl_->ready_mutex);
    impl_->ready_cv.wait_for(lock, 20s, [&] { return impl_->render_ready; });
  }
  threads_.emplace_back([this] { run_pose(); });
  if (options_.render) {
    if (impl_->surface_capture) {
      threads_.emplace_back([this] { run_surface_capture(); });
    } else {
      threads_.emplace_back([this] { run_surface(); });
    }
    threads_.emplace_back([this] { run_colour(); });
    threads_.emplace_back([this] { run_toon_output(); });
  }
  impl_->thread_count = static_cast<int>(threads_.size());

  // Driver callbacks only hand the sample on. In real time a full ingest queue drops its oldest
  // item (counted); the as-fast-as-possible harness waits instead, which back-pressures the
  // source through its transport.
  auto hand_on = [this](IngestItem item) {
    if (options_.realtime) {
      impl_->q_ingest.push(std::move(item));
    } else {
      push_waiting(impl_->q_ingest, std::move(item), stopping_);
    }
  };
  StageDevices::Callbacks cb;
  cb.markers = [this, hand_on](std::shared_ptr<const stage::MarkerFrame> f) {
    impl_->marker_frames.fetch_add(1, std::memory_order_relaxed);
    hand_on({std::move(f), nullptr, std::nullopt});
  };
  cb.camera = [this](std::shared_ptr<const stage::CameraFrame> f) {
    impl_->camera_frames.fetch_add(1, std::memory_order_relaxed);
    if (impl_->overlay) impl_->overlay->add(f);
    impl_->q_cameras.push(std::move(f));  // never waits: colour only
  };
  cb.surface = [this](std::shared_ptr<const drivers::SurfaceFrame> f) {
    impl_->q_capture.push(std::move(f));  // never waits: the oldest goes when the thread lags
  };
  cb.sync = [this](const stage::SyncPulse& p) {
    impl_->sync_pulses.fetch_add(1, std::memory_order_relaxed);
    impl_->q_ingest.push({nullptr, nullptr, p});
  };
  if (Status s = impl_->devices->start(std::move(cb)); !s) {
    stop();
    return s;
  }
  return Status::ok();
}

void Pipeline::stop() {
  if (!running_.exchange(false)) return;
  stopping_ = true;
  const Nanos t0 = monotonic_now_ns();
  if (impl_->devices) impl_->devices->stop();  // no callback runs after this
  const Nanos t1 = monotonic_now_ns();
  impl_->q_ingest.close();
  impl_->q_cameras.close();
  for (auto* q : {&impl_->q_surface, &impl_->q_render, &impl_->q_toon}) q->close();
  impl_->q_colour.close();
  impl_->q_capture.close();
  for (auto& t : threads_) t.join();
  threads_.clear();
  log::get("pipeline")
      ->info("stopped: devices {:.0f} ms, stages {:.0f} ms", (t1 - t0) * 1e-6,
             (monotonic_now_ns() - t1) * 1e-6);
}

bool Pipeline::finished() const {
  return impl_->thread_count > 0 && impl_->finished_threads.load() >= impl_->thread_count;
}

// The pose path on one thread: synchronise, solve, filter, stretch and send. Together they take
// tens of microseconds a frame; a thread hand-off between them cost up to ~2 ms at p99 on a busy
// 2-core VM (a woken thread waits for a core), which is most of the latency the daemon adds
// (docs/performance.md, Latency). The costly stages keep their own threads and queues.
std::string Pipeline::stalled_thread(stage::Nanos limit) const {
  const Nanos now = monotonic_now_ns();
  for (const auto& h : impl_->heartbeats) {
    const Nanos at = h.at.load(std::memory_order_relaxed);
    if (at > 0 && !h.done.load() && now - at > limit) return h.name;
  }
  return {};
}

void Pipeline::run_pose() {
  pthread_setname_np(pthread_self(), "ts-pose");  // top -H, gdb, /proc/PID/task
  Beat beat(impl_->heartbeats[0], "ts-pose");
  if (options_.realtime) {  // the as-fast-as-possible harness must not hog a core
    const int prio = latency_critical_priority();
    switch (make_thread_latency_critical(prio)) {
      case LatencyScheduling::kRealtime:
        log::get("pipeline")->info("pose path: SCHED_FIFO priority {}", prio);
        break;
      case LatencyScheduling::kShortSlice:
      case LatencyScheduling::kNormal:
        log::get("pipeline")
            ->warn(
                "pose path: real-time scheduling {} (pipeline.realtime_priority {}); poses "
                "may wait ms for a core while the renderer runs. Grant it with LimitRTPRIO= "
                "(systemd) or CAP_SYS_NICE",
                prio > 0 ? "refused" : "off", prio);
        break;
    }
  }
  auto logger = log::get("pipeline");
  const auto& camera_ids = impl_->devices->camera_ids();
  // The pose path never waits for cameras: a synchroniser without cameras maps the marker clock
  // to the host clock and emits each frame at once. The colour branch has its own, which holds a
  // marker frame until its camera frames are in (or max_wait).
  stage::SynchroniserOptions pose_opt;
  stage::Synchroniser pose_sync(pose_opt);
  stage::SynchroniserOptions colour_opt;
  colour_opt.cameras = camera_ids;
  for (const auto& cc : config_.cameras) {
    // Sim and V4L2 timestamps are CLOCK_MONOTONIC already; GigE Vision cameras have their own.
    colour_opt.camera_clocks.push_back({cc.backend != "aravis", 0});
  }
  colour_opt.match_tolerance_ns = static_cast<Nanos>(config_.pipeline.max_skew_ms * 1e6);
  colour_opt.max_wait_ns = std::max<Nanos>(
      colour_opt.match_tolerance_ns * 3,
      static_cast<Nanos>(
          2e9 / std::max(1.0, config_.cameras.empty() ? 30.0 : config_.cameras.front().fps)));
  colour_opt.max_camera_buffer = 4;  // images: a few per camera are enough to match
  stage::Synchroniser colour_sync(colour_opt);
  // The video colour is projected onto the template; a captured surface brings its own.
  const bool colour = options_.render && !camera_ids.empty() && !impl_->surface_capture;
  // The captured poses (metres, and the root's rotation) by marker sequence, until the colour
  // synchroniser emits their instant.
  std::deque<std::pair<std::uint64_t, std::pair<Eigen::MatrixX3d, Eigen::Matrix3d>>> recent;
  std::vector<Eigen::Affine3d> fk;

  std::uint64_t frames_in = 0;
  Nanos last_marker = 0;
  std::uint64_t restarts = 0;
  std::uint64_t calibration = impl_->solve->calibration_version();
  PoseSolveStage& solve = *impl_->solve;
  StylizeStage& stylize = *impl_->stylize;
  PoseOutputStage& output = *impl_->pose_out;

  // The stages' hand-offs, built once (no allocation per frame). After the pose is out, the
  // surface branch gets the frame: waking its thread can cost this one its core.
  const PoseStage::Emit to_surface = [&](FramePtr f) {
    last_output_ns_.store(monotonic_now_ns());
    poses_out_.fetch_add(1, std::memory_order_relaxed);
    lookahead_s_.store(f->lookahead_s);
    if (!options_.render || impl_->surface_capture) return;
    auto job = std::make_shared<RenderJob>();
    job->index = f->index;
    job->stamps = f->stamps;
    job->lookahead_s = f->lookahead_s;
    const auto& sf = f->stylized;
    if (impl_->cage_exaggeration) {
      // The cage filter is the surface's own LoG: it gets the captured skeleton.
      job->joints = sf.original * impl_->metres_per_unit;
      job->root_rotation = motion::local_transform(skeleton_, 0, f->pose).linear();
    } else {
      job->joints = sf.stretched * impl_->metres_per_unit;
      job->root_rotation = sf.rotations.empty() ? Eigen::Matrix3d::Identity()
                                                : sf.rotations.front().toRotationMatrix();
    }
    impl_->q_surface.push(std::move(job));
  };
  const PoseStage::Emit to_output = [&](FramePtr f) {
    const Nanos t0 = monotonic_now_ns();
    f->stamps.solved = t0;
    output.push(std::move(f), to_surface);
    time_stage("pose_out", t0, monotonic_now_ns());
  };
  const PoseStage::Emit to_stylize = [&](FramePtr f) {
    if (colour) {
      // The captured pose of this instant, for the colour branch (metres).
      if (f->local_rotations.empty()) {
        motion::forward_kinematics(solve.skeleton(), f->pose, fk);
      } else {
        motion::forward_kinematics(solve.skeleton(), f->pose, f->local_rotations, fk);
      }
      Eigen::MatrixX3d p(static_cast<Eigen::Index>(fk.size()), 3);
      for (std::size_t j = 0; j < fk.size(); ++j)
        p.row(static_cast<Eigen::Index>(j)) =
            fk[j].translation().transpose() * impl_->metres_per_unit;
      recent.emplace_back(
          f->index, std::make_pair(std::move(p), fk.empty() ? Eigen::Matrix3d::Identity()
                                                            : Eigen::Matrix3d(fk[0].linear())));
      while (recent.size() > 512) recent.pop_front();
    }
    if (solve.calibration_version() != calibration) {  // the marker calibration refined a bone
      calibration = solve.calibration_version();
      stylize.set_offsets(solve.skeleton());
    }
    const Nanos t0 = monotonic_now_ns();
    stylize.push(std::move(f), to_output);
    time_stage("stylize", t0, monotonic_now_ns());
  };
  auto solve_frame = [&](const stage::StageFrame& sf, Nanos now) {
    const Nanos t0 = monotonic_now_ns();
    auto f = std::make_shared<PipelineFrame>();
    f->index = sf.markers->sequence;
    f->stamps.capture = sf.capture_time_ns;
    f->stamps.receipt = sf.markers->host_receipt_ns;
    f->stamps.synchronised = now;
    f->markers = sf.markers;
    bool solved = false;
    solve.push(std::move(f), [&](FramePtr out) {
      time_stage("solve", t0, monotonic_now_ns());
      solved = true;
      to_stylize(std::move(out));
    });
    if (!solved) time_stage("solve", t0, monotonic_now_ns());
  };
  bool drained = false;
  auto drain = [&] {  // the end of a finite stream: the last L frames, reflected boundary
    if (drained) return;
    drained = true;
    stylize.drain(to_output);
    log::get("pipeline")->info("end of the source's stream: {} poses out", poses_out_.load());
  };

  while (!stopping_) {
    impl_->heartbeats[0].at.store(monotonic_now_ns(), std::memory_order_relaxed);
    auto item = impl_->q_ingest.pop(20ms);
    const Nanos now = monotonic_now_ns();
    // The pose first: the colour branch's bookkeeping waits until this frame's pose is out.
    if (item && item->markers) {
      ++frames_in;
      last_marker = now;
      drained = false;
      pose_sync.push_markers(item->markers);
    } else if (!item && impl_->q_ingest.closed()) {
      break;
    }
    for (const auto& sf : pose_sync.poll(now)) solve_frame(sf, monotonic_now_ns());
    if (item && colour) {
      if (item->markers) {
        colour_sync.push_markers(item->markers);
      } else if (item->sync) {
        colour_sync.push_sync(*item->sync);
      }
    }
    while (auto cam = impl_->q_cameras.try_pop())
      if (colour) colour_sync.push_camera(*cam);
    if (pose_sync.stats().marker_restarts != restarts) {
      // The source's frame counter started over (a replug): the solver's gap state, the
      // stylizer's window and the poses kept by sequence belong to the old stream.
      restarts = pose_sync.stats().marker_restarts;
      logger->info("markers: the source's frame counter started over (restart {})", restarts);
      for (PoseStage* s : {static_cast<PoseStage*>(&solve), static_cast<PoseStage*>(&stylize)})
        s->reset();
      recent.clear();
    }
    if (colour) {
      for (auto& sf : colour_sync.poll(now)) {
        impl_->sync_stage_frames.fetch_add(1, std::memory_order_relaxed);
        if (std::none_of(sf.cameras.begin(), sf.cameras.end(), [](const auto& c) { return c; }))
          continue;
        const std::uint64_t seq = sf.markers->sequence;
        auto it = std::find_if(recent.begin(), recent.end(),
                               [&](const auto& r) { return r.first == seq; });
        if (it == recent.end()) continue;
        impl_->sync_frames_with_cameras.fetch_add(1, std::memory_order_relaxed);
        // rho is a running mean: an instant that comes while the colour thread is busy is
        // passed over (counted), never queued to be dropped later.
        if (impl_->q_colour.counters().depth > 0) {
          impl_->colour_deferred.fetch_add(1, std::memory_order_relaxed);
          continue;
        }
        auto job = std::make_shared<ColourJob>();
        job->positions = it->second.first;
        job->root_rotation = it->second.second;
        job->cameras = std::move(sf.cameras);
        impl_->q_colour.push(std::move(job));
      }
      while (!recent.empty() && recent.front().first + 256 < recent.back().first)
        recent.pop_front();
    }
    // A finite source (a file played once) that delivered its last frame: emit the rest.
    if (!item && frames_in > 0 && impl_->devices->markers_finished() &&
        impl_->q_ingest.counters().depth == 0) {
      for (const auto& sf : pose_sync.flush(monotonic_now_ns()))
        solve_frame(sf, monotonic_now_ns());
      drain();
    }
    // End of a bounded run (harness): the source has delivered its frames, or went quiet.
    if (options_.max_frames >= 0 && (frames_in >= static_cast<std::uint64_t>(options_.max_frames) ||
                                     (frames_in > 0 && now - last_marker > 2'000'000'000))) {
      break;
    }
  }
  for (const auto& sf : pose_sync.flush(monotonic_now_ns())) solve_frame(sf, monotonic_now_ns());
  // End of stream (harness): the last L frames come out with the reflected boundary.
  if (!stopping_) drain();
  impl_->q_surface.close();
  impl_->q_colour.close();
  impl_->finished_threads.fetch_add(1);
}

void Pipeline::run_surface() {
  pthread_setname_np(pthread_self(), "ts-surface");  // top -H, gdb, /proc/PID/task
  Beat beat(impl_->heartbeats[1], "ts-surface");
  auto logger = log::get("pipeline");
  const auto& perf = impl_->performer;
  surface::SkinningOptions so;
  so.method = config_.surface.skinning == "dqs" ? surface::SkinningMethod::kDualQuaternion
                                                : surface::SkinningMethod::kLinear;
  surface::Skinner skinner(perf.skeleton, perf.mesh.V, perf.weights, so);
  // The cage filter (paper §4.1): the template is bound to a humanoid cage with harmonic
  // coordinates once, and the LoG filter runs on the cage handles' trajectories at the marker
  // rate, adding its own lookahead to the toon path.
  std::unique_ptr<surface::CageFilter> cage_filter;
  std::uint64_t version = ~0ull;
  if (impl_->cage_exaggeration) {
    try {
      const auto b = surface::bounds(perf.mesh.V);
      surface::HumanoidCageOptions co;
      co.margin = 0.02 * (b.row(1) - b.row(0)).maxCoeff();
      const surface::TriMesh cage = impl_->cage.vertex_count() > 0
                                        ? impl_->cage
                                        : surface::make_humanoid_cage(perf.mesh, perf.skeleton, co);
      surface::HarmonicOptions ho;
      ho.resolution = config_.surface.cage_resolution;
      surface::HarmonicReport hr;
      const Eigen::MatrixXd W = surface::harmonic_coordinates(cage, perf.mesh.V, ho, &hr);
      surface::CageFilterParams cp;
      cp.filter = cage_filter_params(params_->get());
      cage_filter = std::make_unique<surface::CageFilter>(surface::reduce_weights(W, 16), cage.V,
                                                          impl_->rate_hz, cp);
      logger->info("cage filter: {} handles, harmonic coordinates on a {}x{}x{} grid in {:.2f} s",
                   cage.vertex_count(), hr.grid.x(), hr.grid.y(), hr.grid.z(), hr.total_seconds);
    } catch (const std::exception& e) {
      logger->error("cage filter off: {}", e.what());
    }
  }
  logger->info(
      "surface: {} skinning of the template from the {} joints ({} of {} template joints "
      "matched){}",
      config_.surface.skinning, cage_filter ? "captured" : "stylized (stretched)",
      impl_->retarget->matched_joints(), impl_->retarget->target_joints(),
      cage_filter ? ", cage filter (surface.exaggeration: cage)" : "");
  RenderGate gate(config_.render.fps, impl_->rate_hz, impl_->render_deferred);
  std::optional<CageWindow> window;
  if (cage_filter) window.emplace(*cage_filter);
  Eigen::MatrixX3d mapped;
  Eigen::MatrixXd V, V_out;
  // Only the frame the renderer takes is copied into a render job.
  auto hand_on = [&](RenderPtr job, const Eigen::MatrixXd& skinned) {
    job->mesh.V = skinned;
    job->mesh.F = perf.mesh.F;
    {
      std::lock_guard lock(impl_->rho_mutex);
      job->mesh.C = impl_->rho ? *impl_->rho : perf.mesh.C;
    }
    impl_->q_render.push(std::move(job));
  };
  while (true) {
    impl_->heartbeats[1].at.store(monotonic_now_ns(), std::memory_order_relaxed);
    auto item = impl_->q_surface.pop(200ms);
    if (!item) {
      if (impl_->q_surface.closed()) break;
      continue;
    }
    RenderPtr job = std::move(*item);
    const Nanos t0 = monotonic_now_ns();
    if (!cage_filter) {  // only the frames the renderer takes need a surface
      if (gate.takes(job->stamps.capture, impl_->q_render)) {
        impl_->retarget->map(job->joints, job->root_rotation, mapped);
        skinner.pose_from_positions(job->root_rotation, mapped);
        skinner.skin(V);
        hand_on(std::move(job), V);
      }
      time_stage("surface", t0, monotonic_now_ns());
      continue;
    }
    impl_->retarget->map(job->joints, job->root_rotation, mapped);
    skinner.pose_from_positions(job->root_rotation, mapped);
    if (params_->version() != version) {  // a frame boundary
      version = params_->version();
      surface::CageFilterParams cp = cage_filter->params();
      cp.filter = cage_filter_params(params_->get());
      cage_filter->set_params(cp);
    }
    skinner.skin(V);
    if (RenderPtr done = window->push(std::move(job), V, V_out);
        done && gate.takes(done->stamps.capture, impl_->q_render)) {
      done->lookahead_s += static_cast<double>(cage_filter->lookahead_frames()) / impl_->rate_hz;
      hand_on(std::move(done), V_out);
    }
    time_stage("surface", t0, monotonic_now_ns());
  }
  impl_->q_render.close();
  impl_->finished_threads.fetch_add(1);
}

// A dense captured surface (paper §4.1, surface.source): the sequence is bound once to a box cage
// around its first frame with harmonic coordinates, and the LoG runs on the handle trajectories
// at the source's rate, as `toonstage cage-filter` does to a folder: the toon view shows the
// exaggerated capture, its lookahead is the cage filter's.
void Pipeline::run_surface_capture() {
  pthread_setname_np(pthread_self(), "ts-surface");  // top -H, gdb, /proc/PID/task
  Beat beat(impl_->heartbeats[1], "ts-surface");
  auto logger = log::get("pipeline");
  const drivers::SurfaceSource& source = *impl_->devices->surface_source();
  const double rate = source.rate_hz();
  const double scale = source.metres_per_unit();
  std::unique_ptr<surface::CageFilter> cage_filter;
  std::uint64_t version = ~0ull;
  RenderGate gate(config_.render.fps, rate, impl_->render_deferred);
  std::optional<CageWindow> window;
  Eigen::MatrixXd V, V_out;
  bool failed = false;
  while (true) {
    impl_->heartbeats[1].at.store(monotonic_now_ns(), std::memory_order_relaxed);
    auto item = impl_->q_capture.pop(200ms);
    if (!item) {
      if (impl_->q_capture.closed()) break;
      continue;
    }
    const drivers::SurfaceFrame& sf = **item;
    const Nanos t0 = monotonic_now_ns();
    V = sf.vertices * scale;
    if (!cage_filter && !failed) {
      try {
        const auto b = surface::bounds(V);
        const surface::TriMesh cage =
            surface::make_box_cage(V, 0.02 * (b.row(1) - b.row(0)).maxCoeff(), {4, 8, 3});
        surface::HarmonicOptions ho;
        ho.resolution = config_.surface.cage_resolution;
        surface::HarmonicReport hr;
        const Eigen::MatrixXd W = surface::harmonic_coordinates(cage, V, ho, &hr);
        surface::CageFilterParams cp;
        cp.filter = cage_filter_params(params_->get());
        cage_filter =
            std::make_unique<surface::CageFilter>(surface::reduce_weights(W, 16), cage.V, rate, cp);
        version = params_->version();
        window.emplace(*cage_filter);
        logger->info(
            "surface capture: {} vertices at {} Hz, box cage of {} handles, harmonic "
            "coordinates on a {}x{}x{} grid in {:.2f} s, lookahead {} frames",
            V.rows(), rate, cage.vertex_count(), hr.grid.x(), hr.grid.y(), hr.grid.z(),
            hr.total_seconds, cage_filter->lookahead_frames());
      } catch (const std::exception& e) {
        failed = true;  // the capture is shown as it is
        logger->error("surface capture: no cage filter ({}); the capture is shown unfiltered",
                      e.what());
      }
    }
    if (cage_filter && params_->version() != version) {  // a frame boundary
      version = params_->version();
      surface::CageFilterParams cp = cage_filter->params();
      cp.filter = cage_filter_params(params_->get());
      cage_filter->set_params(cp);
    }
    auto job = std::make_shared<RenderJob>();
    job->index = sf.sequence;
    job->stamps.capture = sf.host_receipt_ns;
    job->stamps.receipt = sf.host_receipt_ns;
    job->mesh.F = source.faces();
    job->mesh.C = sf.colours;
    RenderPtr done;
    if (window) {
      done = window->push(std::move(job), V, V_out);
      if (done) {
        done->mesh.V = V_out;
        done->lookahead_s = static_cast<double>(cage_filter->lookahead_frames()) / rate;
      }
    } else {
      done = std::move(job);
      done->mesh.V = V;
    }
    if (done && gate.takes(done->stamps.capture, impl_->q_render)) {
      done->stamps.filtered = monotonic_now_ns();
      impl_->q_render.push(std::move(done));
    }
    time_stage("surface", t0, monotonic_now_ns());
  }
  impl_->q_render.close();
  impl_->finished_threads.fetch_add(1);
}

// Video-infused colour (paper §4.2): each synchronised instant's captured surface (the template
// skinned from the solved, unfiltered joints) is coloured from the calibrated cameras' frames;
// rho is the running mean, smoothed by diffusion-contraction and handed to the render branch.
void Pipeline::run_colour() {
  pthread_setname_np(pthread_self(), "ts-colour");  // top -H, gdb, /proc/PID/task
  Beat beat(impl_->heartbeats[2], "ts-colour");
  auto logger = log::get("colour");
  set_thread_niceness(kBestEffortNiceness);
  const auto& perf = impl_->performer;
  const auto& models = impl_->devices->camera_models();
  const int nv = perf.mesh.vertex_count();
  surface::Skinner skinner(perf.skeleton, perf.mesh.V, perf.weights);
  appearance::ProjectiveColour colour(nv);
  appearance::DiffusionContraction smooth(perf.mesh.F, nv);
  Eigen::MatrixXd V, N;
  Eigen::MatrixX3d mapped;
  std::vector<appearance::CameraObservation> views;
  Nanos next_publish = 0;
  const auto usable = std::count_if(models.begin(), models.end(), [](const auto& m) { return m; });
  logger->info("projective colour from {} of {} cameras (calibrated), {} vertices", usable,
               models.size(), nv);
  // Skinning keeps the topology and (for a closed template) the winding: back faces are culled
  // from the visibility maps of every frame.
  const surface::Closure closure = surface::closure(perf.mesh.V, perf.mesh.F);
  while (true) {
    impl_->heartbeats[2].at.store(monotonic_now_ns(), std::memory_order_relaxed);
    auto item = impl_->q_colour.pop(200ms);
    if (!item) {
      if (impl_->q_colour.closed()) break;
      continue;
    }
    const ColourJob& job = **item;
    const Nanos t0 = monotonic_now_ns();
    try {
      impl_->retarget->map(job.positions, job.root_rotation, mapped);
      skinner.pose_from_positions(job.root_rotation, mapped);
      skinner.skin(V);
      N = surface::vertex_normals(V, perf.mesh.F);
      views.clear();
      for (std::size_t c = 0; c < job.cameras.size() && c < models.size(); ++c) {
        if (!job.cameras[c] || !models[c] || job.cameras[c]->image.empty()) continue;
        const auto& cam = *models[c];
        if (job.cameras[c]->image.cols != cam.width || job.cameras[c]->image.rows != cam.height)
          continue;
        appearance::CameraObservation o;
        o.camera = &cam;
        o.image = job.cameras[c]->image;
        // Visibility from a CPU z-buffer at half size: on llvmpipe 20x cheaper than GL depth
        // maps for the same decisions (docs/performance.md, Appearance).
        o.depth = appearance::rasterise_depth(V, perf.mesh.F, cam, std::max(1, cam.width / 2),
                                              std::max(1, cam.height / 2), 0.01, closure);
        views.push_back(std::move(o));
      }
      if (!views.empty()) {
        colour.add_frame(V, N, views);
        impl_->colour_frames.fetch_add(1, std::memory_order_relaxed);
      }
      const Nanos now = monotonic_now_ns();
      if (colour.frames_added() > 0 && now >= next_publish) {
        next_publish = now + 250'000'000;  // rho changes slowly: four updates a second
        const LiveParams p = params_->get();
        appearance::DiffusionContractionParams dp;
        dp.mu = p.mu;
        dp.iterations = p.diffusion_iterations;
        const Eigen::VectorXi& seen = colour.frame_counts();
        auto rho =
            std::make_shared<const Eigen::MatrixXf>(smooth.apply(colour.colours(), dp, &seen));
        std::lock_guard lock(impl_->rho_mutex);
        impl_->rho = std::move(rho);
      }
    } catch (const std::exception& e) {
      impl_->colour_errors.fetch_add(1, std::memory_order_relaxed);
      logger->error("colour: {}", e.what());
    }
    time_stage("colour", t0, monotonic_now_ns());
  }
  impl_->finished_threads.fetch_add(1);
}

void Pipeline::run_render() {
  pthread_setname_np(pthread_self(), "ts-render");  // top -H, gdb, /proc/PID/task
  Beat beat(impl_->heartbeats[3], "ts-render");
  auto logger = log::get("render");
  set_thread_niceness(kBestEffortNiceness);  // before the EGL context: llvmpipe inherits it
  const int W = config_.render.width, H = config_.render.height;
  std::unique_ptr<render::ToonRenderer> renderer;
  try {
    renderer = std::make_unique<render::ToonRenderer>(W, H);  // EGL context: this thread's
    impl_->renderer_name = renderer->gl_renderer();
    logger->info("toon renderer {}x{} on {}", W, H, impl_->renderer_name);
  } catch (const std::exception& e) {
    logger->error("no toon renderer ({}); the toon view shows the skeleton only", e.what());
  }

  // A front view of the performer's walking circle (0.8 m radius, up to ~2.2 m with a jump); a
  // captured surface is framed by its first frame instead (its size and place are its own).
  auto camera =
      appearance::Camera::look_at("monitor", W, H, 38.0, {0.0, 1.1, 5.2}, {0.0, 0.95, 0.0});
  bool framed = !impl_->surface_capture;
  CameraOverlay* overlay = impl_->overlay.get();
  if (overlay) {
    camera = overlay->render_camera(W, H);
    framed = true;  // the stage camera's own pose, whatever the figure
  }
  if (renderer) {
    // The first frames compile shaders and JIT llvmpipe's rasteriser (hundreds of ms): do it
    // before the stream starts rather than on live frames.
    try {
      for (int i = 0; i < 3; ++i) (void)renderer->render_toon(impl_->performer.mesh, camera);
    } catch (const std::exception& e) {
      logger->error("render warm-up: {}", e.what());
    }
  }
  {
    std::lock_guard lock(impl_->ready_mutex);
    impl_->render_ready = true;
  }
  impl_->ready_cv.notify_all();
  std::uint64_t version = ~0ull;
  const std::vector<int> params{cv::IMWRITE_JPEG_QUALITY, config_.render.jpeg_quality};
  std::vector<unsigned char> buf;
  cv::Mat frame;
  while (true) {
    impl_->heartbeats[3].at.store(monotonic_now_ns(), std::memory_order_relaxed);
    auto item = impl_->q_render.pop(200ms);
    if (!item) {
      if (impl_->q_render.closed()) break;
      continue;
    }
    RenderPtr job = std::move(*item);
    const Nanos t0 = monotonic_now_ns();
    if (!framed && job->mesh.V.rows() > 0) {
      const auto b = surface::bounds(job->mesh.V);
      const Eigen::Vector3d m = 0.5 * (b.row(0) + b.row(1)).transpose();
      const double size = std::max(1e-6, (b.row(1) - b.row(0)).maxCoeff());
      const cv::Vec3d centre(m.x(), m.y(), m.z());
      camera = appearance::Camera::look_at("monitor", W, H, 38.0,
                                           centre + cv::Vec3d(0.0, 0.1 * size, 1.9 * size), centre);
      framed = true;
    }
    if (params_->version() != version) {
      version = params_->version();
      const LiveParams p = params_->get();
      if (renderer) {
        render::ToonParams tp = renderer->params();
        tp.beta = p.beta;
        tp.toon_map = toon_map_of(p);
        tp.outline_width_px = p.outline ? 3.0 : 0.0;
        try {
          renderer->set_params(tp);
        } catch (const std::exception& e) {
          logger->error("toon parameters: {}", e.what());
        }
      }
    }
    cv::Mat background;
    if (overlay) {
      if (const CameraOverlay::Pick pick = overlay->pick(job->stamps.capture); pick.frame) {
        background = overlay->background(*pick.frame, W, H);
        job->view_offset_ms = static_cast<double>(pick.offset_ns) * 1e-6;
      }
    }
    if (renderer) {
      try {
        frame = renderer->render_toon(job->mesh, camera, background);
      } catch (const std::exception& e) {
        impl_->render_errors.fetch_add(1);
        logger->error("render: {}", e.what());
        continue;
      }
    } else {
      if (!background.empty()) {
        frame = background;
      } else {
        frame.create(H, W, CV_8UC3);
        frame.setTo(cv::Scalar(255, 255, 255));
      }
      for (int j = 1; j < skeleton_.size() && job->joints.rows() == skeleton_.size(); ++j) {
        const int par = skeleton_.joint(j).parent;
        auto px = [&](int k) {
          const cv::Point2d q =
              camera.project({job->joints(k, 0), job->joints(k, 1), job->joints(k, 2)});
          return cv::Point(static_cast<int>(q.x), static_cast<int>(q.y));
        };
        cv::line(frame, px(par), px(j), cv::Scalar(160, 60, 30), 6, cv::LINE_AA);
      }
    }
    const Nanos t1 = monotonic_now_ns();
    job->stamps.rendered = t1;
    cv::imencode(".jpg", frame, buf, params);
    job->jpeg = std::make_shared<const std::string>(buf.begin(), buf.end());
    const Nanos t2 = monotonic_now_ns();
    job->stamps.encoded = t2;
    impl_->q_toon.push(std::move(job));
    time_stage("render", t0, t1);
    time_stage("encode", t1, t2);
  }
  renderer.reset();
  impl_->q_toon.close();
  impl_->finished_threads.fetch_add(1);
}

void Pipeline::run_toon_output() {
  pthread_setname_np(pthread_self(), "ts-toon-out");  // top -H, gdb, /proc/PID/task
  Beat beat(impl_->heartbeats[4], "ts-toon-out");
  while (true) {
    impl_->heartbeats[4].at.store(monotonic_now_ns(), std::memory_order_relaxed);
    auto item = impl_->q_toon.pop(200ms);
    if (!item) {
      if (impl_->q_toon.closed()) break;
      continue;
    }
    RenderPtr job = std::move(*item);
    const Nanos t0 = monotonic_now_ns();
    job->stamps.sent = t0;
    if (MonitorServer* monitor = monitor_.load(std::memory_order_acquire)) {
      // Timed from when the frame could have been shown at the earliest (capture + lookahead).
      monitor->publish_jpeg(*job->jpeg,
                            job->stamps.capture + static_cast<Nanos>(job->lookahead_s * 1e9));
      // The toon frame's stamps (issue: latency you can see), as the pose events carry theirs.
      const auto& st = job->stamps;
      // The skeleton the figure was skinned from, as the pose events give it (units, joints).
      // (None for a captured surface: it has no skeleton.)
      nlohmann::json joints = nlohmann::json::array();
      for (const int j : impl_->joints.joints) {
        if (j >= job->joints.rows()) break;
        joints.push_back({job->joints(j, 0) / impl_->metres_per_unit,
                          job->joints(j, 1) / impl_->metres_per_unit,
                          job->joints(j, 2) / impl_->metres_per_unit});
      }
      nlohmann::json ev{
          {"frame", job->index},
          {"lookahead_ms", job->lookahead_s * 1e3},
          {"view", impl_->overlay ? impl_->overlay->camera() : "front"},
          {"view_offset_ms", std::isnan(job->view_offset_ms) ? nlohmann::json(nullptr)
                                                             : nlohmann::json(job->view_offset_ms)},
          {"joints", std::move(joints)},
          {"stamps",
           {{"capture", st.capture},
            {"receipt", st.receipt},
            {"synchronised", st.synchronised},
            {"filtered", st.filtered},
            {"solved", st.solved},
            {"rendered", st.rendered},
            {"encoded", st.encoded},
            {"sent", st.sent}}}};
      monitor->publish_event("toon", ev.dump());
    }
    if (recorder_ && recorder_->recording()) {
      auto r = std::make_shared<RecordItem>();
      r->type = RecordType::kToon;
      r->index = job->index;
      r->capture_ns = job->stamps.capture;
      r->jpeg = job->jpeg;
      recorder_->submit(std::move(r));
    }
    {
      std::lock_guard lock(impl_->jpeg_mutex);
      impl_->latest_jpeg = job->jpeg;
    }
    impl_->toon_capture_to_sent.add(t0 - job->stamps.capture);
    toon_out_.fetch_add(1, std::memory_order_relaxed);
    time_stage("toon_out", t0, monotonic_now_ns());
  }
  impl_->finished_threads.fetch_add(1);
}

std::shared_ptr<const std::string> Pipeline::latest_jpeg() const {
  std::lock_guard lock(impl_->jpeg_mutex);
  return impl_->latest_jpeg;
}

TakeSetup Pipeline::take_setup() const {
  TakeSetup t;
  t.skeleton = impl_->stylize->take_skeleton();
  t.frame_time = 1.0 / impl_->rate_hz;
  // The raw markers are recorded by set index when the source's ids are set indices, else by
  // the source's own ids (a file's labels); a skeletal source has none.
  if (!impl_->solve->skeletal()) {
    t.marker_labels = impl_->solve->marker_set().labels();
    if (impl_->devices) {
      if (auto labels = impl_->devices->marker_labels(); !labels.empty()) t.marker_labels = labels;
    }
  }
  t.marker_rate_hz = impl_->rate_hz;
  t.video_fps = std::min(config_.render.fps, impl_->rate_hz);
  t.meta = {{"stage", config_.stage_name},
            {"config_file", config_.file.string()},
            {"params", to_json(params_->get())}};
  return t;
}

std::string Pipeline::skeleton_json() const {
  nlohmann::json j{{"names", impl_->joints.names}, {"parents", impl_->joints.parents}};
  return j.dump();
}

Status Pipeline::add_edit(const nlohmann::json& body, nlohmann::json* out) {
  if (!body.is_object()) return {Status::Code::kInvalidArgument, "the edit must be a JSON object"};
  // One edit as the edits file has it (JSON is YAML's flow syntax): the file's parser checks it,
  // so an edit posted here and one in `stretch.edits` obey the same rules.
  stretch::JointEdit e;
  try {
    std::vector<stretch::JointEdit> parsed =
        stretch::parse_edits("edits: [" + body.dump() + "]", "api");
    e = std::move(parsed.at(0));
  } catch (const std::exception& ex) {
    return {Status::Code::kInvalidArgument, ex.what()};
  }
  if (skeleton_.find(e.joint) < 0)
    return {Status::Code::kInvalidArgument, "joint: no joint '" + e.joint + "' in the skeleton"};
  params_->add_live_edit(e);
  log::get("pipeline")
      ->info("joint edit: {} {} [{}, {}, {}]", e.joint, e.absolute ? "target" : "offset",
             e.value[0], e.value[1], e.value[2]);
  if (out) *out = edits_json();
  return Status::ok();
}

void Pipeline::clear_edits() {
  params_->clear_live_edits();
  log::get("pipeline")->info("joint edits cleared (the stretch.edits file's stay)");
}

nlohmann::json Pipeline::edits_json() const {
  nlohmann::json list = nlohmann::json::array();
  auto add = [&](const stretch::JointEdit& e, const char* source) {
    nlohmann::json j{{"joint", e.joint},
                     {e.absolute ? "target" : "offset", {e.value[0], e.value[1], e.value[2]}},
                     {"weight", e.weight},
                     {"source", source}};
    if (e.first_frame != 0 || e.last_frame >= 0) j["frames"] = {e.first_frame, e.last_frame};
    list.push_back(std::move(j));
  };
  for (const auto& e : impl_->stylize->file_edits()) add(e, "file");
  for (const auto& e : params_->live_edits()) add(e, "operator");
  return {{"edits", std::move(list)}};
}

std::string Pipeline::edits_yaml() const {
  return stretch::format_edits(impl_->stylize->edits());
}

std::uint64_t Pipeline::total_drops() const {
  std::uint64_t d = 0;
  d += impl_->q_ingest.counters().dropped + impl_->q_colour.counters().dropped +
       impl_->q_cameras.counters().dropped;
  for (auto* q : {&impl_->q_surface, &impl_->q_render, &impl_->q_toon}) d += q->counters().dropped;
  return d;
}

nlohmann::json Pipeline::status() const {
  nlohmann::json j;
  const Nanos now = monotonic_now_ns();
  const bool flowing = last_output_ns_ > 0 && now - last_output_ns_ < 1'000'000'000;
  // "waiting for markers": running, poses came and stopped (a hub unplugged, a playback ended).
  j["state"] = !running_        ? "stopped"
               : flowing        ? "running"
               : poses_out_ > 0 ? "waiting for markers"
                                : "starting";
  j["lookahead_ms"] = lookahead_s_.load() * 1e3;
  j["lookahead_frames"] = static_cast<int>(lookahead_s_.load() * impl_->rate_hz + 0.5);
  j["marker_rate_hz"] = impl_->rate_hz;
  if (impl_->solve) {
    j["pose_source"] = impl_->solve->skeletal() ? "skeleton" : "markers";
    if (!impl_->solve->skeletal()) j["marker_set"] = impl_->solve->marker_set().name;
    j["bad_pose_frames"] = impl_->solve->bad_frames();
  }
  if (impl_->stylize) {
    j["stylizer"] = {{"failed_solves", impl_->stylize->failed_solves()},
                     {"rejected_params", impl_->stylize->rejected_params()}};
  }
  j["surface_exaggeration"] = config_.surface.exaggeration;
  {
    std::lock_guard lock(impl_->character_mutex);
    j["character"] = impl_->character_status;
  }
  j["colour"] = {{"frames", impl_->colour_frames.load()},
                 {"deferred", impl_->colour_deferred.load()},
                 {"errors", impl_->colour_errors.load()},
                 {"synchronised_instants", impl_->sync_stage_frames.load()},
                 {"instants_with_cameras", impl_->sync_frames_with_cameras.load()}};
  j["poses_out"] = poses_out_.load();
  j["toon_frames_out"] = toon_out_.load();
  j["filter_skipped_frames"] = impl_->stylize ? impl_->stylize->skipped_frames() : 0;
  j["render_deferred_frames"] = impl_->render_deferred.load();
  j["renderer"] = impl_->renderer_name;
  nlohmann::json devices = impl_->devices ? impl_->devices->status() : nlohmann::json::array();
  j["devices"] = devices;
  nlohmann::json queues = nlohmann::json::array();
  const std::pair<const char*, const BoundedQueue<RenderPtr>*> rq[] = {
      {"surface", &impl_->q_surface}, {"render", &impl_->q_render}, {"toon_out", &impl_->q_toon}};
  auto qjson = [](const char* n, const QueueCounters& c) {
    return nlohmann::json{
        {"name", n},          {"depth", c.depth},     {"capacity", c.capacity},
        {"pushed", c.pushed}, {"dropped", c.dropped}, {"high_water", c.high_water}};
  };
  queues.push_back(qjson("ingest", impl_->q_ingest.counters()));
  queues.push_back(qjson("cameras", impl_->q_cameras.counters()));
  queues.push_back(qjson("colour", impl_->q_colour.counters()));
  for (const auto& [n, q] : rq) queues.push_back(qjson(n, q->counters()));
  j["queues"] = queues;
  j["drops"] = total_drops();
  nlohmann::json stages = nlohmann::json::array();
  auto sjson = [](const std::string& n, const LatencySummary& s) {
    nlohmann::json j = to_json(s);
    j["name"] = n;
    return j;
  };
  for (const auto& n : kStages) stages.push_back(sjson(n, impl_->stage_stats.at(n)->summary()));
  stages.push_back(sjson("capture_to_sent", impl_->capture_to_sent.summary()));
  stages.push_back(sjson("added_latency", impl_->added_latency.summary()));
  stages.push_back(sjson("receipt_added_latency", impl_->receipt_added.summary()));
  stages.push_back(sjson("toon_capture_to_sent", impl_->toon_capture_to_sent.summary()));
  j["stages"] = stages;
  return j;
}

std::string Pipeline::metrics() const {
  std::ostringstream m;
  m << "# HELP toonstage_stage_seconds Per-stage processing time (window quantiles).\n"
       "# TYPE toonstage_stage_seconds summary\n";
  auto summary = [&](const std::string& metric, const std::string& label, const LatencySummary& s) {
    m << prometheus_summary(metric, label, s);
  };
  for (const auto& n : kStages)
    summary("toonstage_stage_seconds", "stage=\"" + n + "\"", impl_->stage_stats.at(n)->summary());
  m << "# HELP toonstage_latency_seconds Capture to sent, and the part added beyond the "
       "lookahead.\n"
       "# TYPE toonstage_latency_seconds summary\n";
  summary("toonstage_latency_seconds", "path=\"pose\",what=\"capture_to_sent\"",
          impl_->capture_to_sent.summary());
  summary("toonstage_latency_seconds", "path=\"pose\",what=\"added\"",
          impl_->added_latency.summary());
  summary("toonstage_latency_seconds", "path=\"pose\",what=\"receipt_added\"",
          impl_->receipt_added.summary());
  summary("toonstage_latency_seconds", "path=\"toon\",what=\"capture_to_sent\"",
          impl_->toon_capture_to_sent.summary());
  m << "# HELP toonstage_filter_lookahead_seconds Cartoon filter lookahead L.\n"
       "# TYPE toonstage_filter_lookahead_seconds gauge\n"
       "toonstage_filter_lookahead_seconds "
    << lookahead_s_.load() << "\n";
  m << "# HELP toonstage_queue_dropped_total Frames dropped (oldest first) by a full queue.\n"
       "# TYPE toonstage_queue_dropped_total counter\n";
  const std::pair<const char*, const BoundedQueue<RenderPtr>*> rq[] = {
      {"surface", &impl_->q_surface}, {"render", &impl_->q_render}, {"toon_out", &impl_->q_toon}};
  m << "toonstage_queue_dropped_total{queue=\"ingest\"} " << impl_->q_ingest.counters().dropped
    << "\n";
  m << "toonstage_queue_dropped_total{queue=\"cameras\"} " << impl_->q_cameras.counters().dropped
    << "\n";
  m << "toonstage_queue_dropped_total{queue=\"colour\"} " << impl_->q_colour.counters().dropped
    << "\n";
  for (const auto& [n, q] : rq)
    m << "toonstage_queue_dropped_total{queue=\"" << n << "\"} " << q->counters().dropped << "\n";
  m << "# HELP toonstage_queue_depth Frames waiting in a queue.\n# TYPE toonstage_queue_depth "
       "gauge\n";
  for (const auto& [n, q] : rq)
    m << "toonstage_queue_depth{queue=\"" << n << "\"} " << q->counters().depth << "\n";
  m << "# HELP toonstage_drops_total Frames dropped anywhere in the pipeline.\n"
       "# TYPE toonstage_drops_total counter\ntoonstage_drops_total "
    << total_drops() << "\n";
  m << "# HELP toonstage_render_deferred_total Frames the busy renderer let pass (toon rate "
       "adapts).\n"
       "# TYPE toonstage_render_deferred_total counter\ntoonstage_render_deferred_total "
    << impl_->render_deferred.load() << "\n";
  m << "# HELP toonstage_poses_total Poses emitted.\n# TYPE toonstage_poses_total counter\n"
       "toonstage_poses_total "
    << poses_out_.load() << "\n";
  m << "# HELP toonstage_toon_frames_total Toon frames emitted.\n"
       "# TYPE toonstage_toon_frames_total counter\ntoonstage_toon_frames_total "
    << toon_out_.load() << "\n";
  const auto devs = impl_->devices ? impl_->devices->counts() : std::vector<StageDevices::Counts>{};
  // One family per device counter, a sample per device.
  const auto device_metric = [&](const char* name, const char* type, const char* help, auto field) {
    m << "# HELP " << name << " " << help << "\n# TYPE " << name << " " << type << "\n";
    for (const auto& d : devs) m << name << "{device=\"" << d.name << "\"} " << d.*field << "\n";
  };
  device_metric("toonstage_device_fps", "gauge", "Measured device frame rate.",
                &StageDevices::Counts::fps);
  device_metric("toonstage_device_frames_total", "counter", "Frames a device delivered.",
                &StageDevices::Counts::frames);
  device_metric("toonstage_device_drops_total", "counter",
                "Frames a device produced that never arrived.", &StageDevices::Counts::drops);
  device_metric("toonstage_device_errors_total", "counter",
                "Integrity, protocol and I/O errors of a device.", &StageDevices::Counts::errors);
  device_metric("toonstage_device_reconnects_total", "counter",
                "Times a device was found again after a loss.", &StageDevices::Counts::reconnects);
  return m.str();
}

}  // namespace toonstage::host
