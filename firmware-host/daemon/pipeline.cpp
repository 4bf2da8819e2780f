#include "firmware-host/daemon/pipeline.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <time.h>

#include <condition_variable>
#include <deque>
#include <random>
#include <sstream>

#include "core/appearance/camera.hpp"
#include "core/common/log.hpp"
#include "core/filter/motion_filter.hpp"
#include "core/motion/bvh.hpp"
#include "core/render/toon_map.hpp"
#include "core/render/toon_renderer.hpp"
#include "core/stretch/stretch_solver.hpp"
#include "core/surface/skinning.hpp"
#include "firmware-host/daemon/monitor_server.hpp"
#include "firmware-host/daemon/osc_sender.hpp"
#include "sim/performer/performer.hpp"

namespace toonstage::host {

using namespace std::chrono_literals;
using stage::monotonic_now_ns;
using stage::Nanos;

bool ParamsStore::apply(const nlohmann::json& patch, std::string* error) {
  std::lock_guard lock(mutex_);
  if (!apply_json(patch, params_, error)) return false;
  version_.fetch_add(1, std::memory_order_release);
  return true;
}

void ParamsStore::replace(const LiveParams& p) {
  std::lock_guard lock(mutex_);
  const std::uint64_t v = params_.version;
  params_ = p;
  params_.version = v + 1;
  version_.fetch_add(1, std::memory_order_release);
}

// What flows down the pose path. Each stage owns the frame while it works on it.
struct PipelineFrame {
  std::uint64_t index = 0;
  stage::Stamps stamps;
  std::shared_ptr<const stage::MarkerFrame> markers;
  std::vector<double> channels;       // solved pose, source skeleton channels
  std::vector<double> filtered;       // cartoon-filtered channels
  Eigen::MatrixX3d stretched;         // #J x 3 stretched joint positions
  Eigen::MatrixX4d rotations;         // #J x 4 global rotations (w x y z)
  std::vector<double> take_channels;  // BVH channels of the stretchable take skeleton
  double lookahead_s = 0;
};

// What the render branch needs of a frame (a copy, so the pose path never waits for it).
struct RenderJob {
  std::uint64_t index = 0;
  stage::Stamps stamps;
  std::vector<double> filtered;
  Eigen::MatrixX3d stretched;
  surface::TriMesh mesh;  // skinned
  std::shared_ptr<const std::string> jpeg;
  double lookahead_s = 0;
};

namespace {

const std::vector<std::string> kStages = {"source",  "solve",  "filter", "stretch", "pose_out",
                                          "surface", "render", "encode", "toon_out"};

filter::CartoonFilterParams filter_params(const LiveParams& p) {
  filter::CartoonFilterParams f;
  f.sigma_s = p.sigma_s;
  f.amplitude = p.amplitude;
  f.support_sigmas = p.support_sigmas;
  f.mode = p.filter_mode == "live" ? filter::FilterMode::kLive : filter::FilterMode::kReview;
  return f;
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

void sleep_until_ns(Nanos t) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

// Limb ends stretched away from their anchors (the squash-and-stretch constraints q_l).
struct LimbConstraint {
  int end = -1, anchor = -1;
};

std::vector<LimbConstraint> limb_constraints(const motion::Skeleton& s) {
  const std::pair<const char*, const char*> limbs[] = {{"LeftHand", "LeftArm"},
                                                       {"RightHand", "RightArm"},
                                                       {"LeftFoot", "LeftUpLeg"},
                                                       {"RightFoot", "RightUpLeg"},
                                                       {"Head", "Spine1"}};
  std::vector<LimbConstraint> out;
  for (const auto& [end, anchor] : limbs) {
    const int e = s.find(end), a = s.find(anchor);
    if (e > 0 && a >= 0) out.push_back({e, a});
  }
  return out;
}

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
  explicit Impl(std::size_t depth)
      : q_solve(depth),
        q_filter(depth),
        q_stretch(depth),
        q_pose(depth),
        q_surface(2),
        q_render(2),
        q_toon(depth) {}
  BoundedQueue<FramePtr> q_solve, q_filter, q_stretch, q_pose;
  BoundedQueue<RenderPtr> q_surface, q_render, q_toon;
  std::map<std::string, std::unique_ptr<LatencyStats>> stage_stats;
  LatencyStats capture_to_sent{4096}, added_latency{4096}, toon_capture_to_sent{1024};
  sim::Performer performer;
  motion::MotionClip clip;
  motion::Skeleton take_skeleton;
  std::vector<std::string> names;
  std::vector<int> parents;
  // Source health.
  std::atomic<std::uint64_t> source_frames{0}, filter_skipped{0};
  std::atomic<double> source_fps{0};
  std::atomic<std::uint64_t> render_errors{0}, osc_errors{0}, render_deferred{0};
  mutable std::mutex jpeg_mutex;
  std::shared_ptr<const std::string> latest_jpeg;
  std::string renderer_name = "none";
  std::atomic<int> finished_threads{0};
  // The render thread's EGL set-up takes ~1 s on llvmpipe; the source waits for it so that the
  // start-up never shows up as dropped frames.
  std::mutex ready_mutex;
  std::condition_variable ready_cv;
  bool render_ready = false;
};

Pipeline::Pipeline(const DaemonConfig& config, ParamsStore* params, PipelineOptions options)
    : config_(config),
      params_(params),
      options_(options),
      impl_(std::make_unique<Impl>(static_cast<std::size_t>(config.pipeline.queue_depth))) {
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
  if (name == "toon_capture_to_sent") return impl_->toon_capture_to_sent.summary();
  return impl_->stage_stats.at(name)->summary();
}

std::vector<std::string> Pipeline::joint_names() const {
  return impl_->names;
}

Status Pipeline::start() {
  auto logger = log::get("pipeline");
  if (running_) return {Status::Code::kBusy, "pipeline already running"};
  if (config_.markers.backend != "hub-emulator") {
    // The drivers' factory (sim/devices) is what turns the other backends into sources.
    return {Status::Code::kUnsupported,
            "markers.backend '" + config_.markers.backend +
                "': this build's pipeline has no driver for it yet (only the simulated stage)"};
  }
  try {
    sim::PerformerOptions po;
    impl_->performer = sim::make_performer(po);
    impl_->clip = sim::performer_motion(config_.performer.seconds, config_.markers.rate_hz);
  } catch (const std::exception& e) {
    return {Status::Code::kInternal, std::string("performer: ") + e.what()};
  }
  skeleton_ = impl_->clip.skeleton;
  impl_->take_skeleton = motion::stretchable_skeleton(skeleton_);
  impl_->names.clear();
  impl_->parents.clear();
  for (const auto& j : skeleton_.joints()) {
    impl_->names.push_back(j.is_end_site ? skeleton_.joint(j.parent).name + "_End" : j.name);
    impl_->parents.push_back(j.parent);
  }
  logger->info("simulated stage: procedural performer ({} vertices, {} joints), {} Hz poses",
               impl_->performer.mesh.vertex_count(), skeleton_.size(), config_.markers.rate_hz);
  logger->info(
      "solve: the marker set solver is not in this build; the sim source delivers the "
      "performer's pose with virtual markers at the joint centres");
  stopping_ = false;
  source_done_ = false;
  running_ = true;
  if (options_.render) {
    threads_.emplace_back([this] { run_render(); });
    std::unique_lock lock(impl_->ready_mutex);
    impl_->ready_cv.wait_for(lock, 20s, [&] { return impl_->render_ready; });
  }
  threads_.emplace_back([this] { run_solve(); });
  threads_.emplace_back([this] { run_filter(); });
  threads_.emplace_back([this] { run_stretch(); });
  threads_.emplace_back([this] { run_pose_output(); });
  if (options_.render) {
    threads_.emplace_back([this] { run_surface(); });
    threads_.emplace_back([this] { run_toon_output(); });
  }
  threads_.emplace_back([this] { run_source(); });
  return Status::ok();
}

void Pipeline::stop() {
  if (!running_.exchange(false)) return;
  stopping_ = true;
  for (auto* q : {&impl_->q_solve, &impl_->q_filter, &impl_->q_stretch, &impl_->q_pose}) q->close();
  for (auto* q : {&impl_->q_surface, &impl_->q_render, &impl_->q_toon}) q->close();
  for (auto& t : threads_) t.join();
  threads_.clear();
}

bool Pipeline::finished() const {
  const int expected = options_.render ? 8 : 5;
  return impl_->finished_threads.load() >= expected;
}

void Pipeline::run_source() {
  const double rate = config_.markers.rate_hz;
  const Nanos period = static_cast<Nanos>(1e9 / rate);
  const auto& clip = impl_->clip;
  const int n = clip.frame_count();
  std::mt19937 rng(config_.performer.seed);
  std::normal_distribution<float> noise(0.0f, static_cast<float>(config_.markers.noise_mm * 1e-3));
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  // Latency test event (performer.step_m): the root jumps along x at known frames, so a
  // harness can find the step in the outputs (scripts/latency.sh).
  int step_channel = -1;
  std::uint64_t step_frames = 0;
  if (config_.performer.step_m != 0.0 && skeleton_.size() > 0) {
    const auto& root = skeleton_.joint(0);
    for (std::size_t c = 0; c < root.channels.size(); ++c)
      if (root.channels[c] == motion::Channel::kXposition)
        step_channel = root.first_channel + static_cast<int>(c);
    step_frames = static_cast<std::uint64_t>(
        std::max(1.0, std::round(config_.performer.step_interval_s * rate)));
  }
  Nanos t0 = monotonic_now_ns();
  Nanos window_start = t0;
  std::uint64_t window_frames = 0;
  for (std::uint64_t i = 0; !stopping_; ++i) {
    if (options_.max_frames >= 0 && static_cast<std::int64_t>(i) >= options_.max_frames) break;
    const Nanos due = t0 + static_cast<Nanos>(i) * period;
    if (options_.realtime) sleep_until_ns(due);
    if (stopping_) break;
    const Nanos start = monotonic_now_ns();
    auto f = std::make_shared<PipelineFrame>();
    f->index = i;
    f->stamps.capture = options_.realtime ? due : start;
    const auto row = clip.frame(static_cast<int>(i % static_cast<std::uint64_t>(n)));
    f->channels.assign(row.begin(), row.end());
    if (step_channel >= 0 && (i / step_frames) % 2 == 1)
      f->channels[static_cast<std::size_t>(step_channel)] += config_.performer.step_m;
    // Virtual markers at the joint centres (what a marker solve would reproduce), with noise
    // and occlusion as configured.
    auto mf = std::make_shared<stage::MarkerFrame>();
    mf->source = "sim-performer";
    mf->sequence = i;
    mf->device_time_us = (f->stamps.capture - t0) / 1000;
    const Eigen::MatrixX3d P = motion::joint_positions(skeleton_, f->channels);
    mf->markers.resize(static_cast<std::size_t>(P.rows()));
    for (Eigen::Index j = 0; j < P.rows(); ++j) {
      auto& m = mf->markers[static_cast<std::size_t>(j)];
      m.id = static_cast<std::uint32_t>(j);
      m.position =
          P.row(j).cast<float>().transpose() + Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
      m.residual = uni(rng) < config_.markers.dropout ? -1.0f : 0.0f;
    }
    const Nanos now = monotonic_now_ns();
    f->stamps.receipt = now;
    mf->host_receipt_ns = now;
    f->markers = std::move(mf);
    if (options_.realtime) {
      impl_->q_solve.push(std::move(f));
    } else {
      // As fast as the pipeline goes: keep the in-flight frames under one queue's depth.
      while (!stopping_ && impl_->q_solve.counters().depth + impl_->q_filter.counters().depth +
                                   impl_->q_stretch.counters().depth +
                                   impl_->q_pose.counters().depth >=
                               impl_->q_solve.counters().capacity) {
        std::this_thread::sleep_for(50us);
      }
      impl_->q_solve.push(std::move(f));
    }
    impl_->source_frames.fetch_add(1, std::memory_order_relaxed);
    time_stage("source", start, now);
    ++window_frames;
    if (now - window_start >= 500'000'000) {  // rate over half-second windows
      impl_->source_fps.store(static_cast<double>(window_frames) * 1e9 /
                              static_cast<double>(now - window_start));
      window_start = now;
      window_frames = 0;
    }
  }
  source_done_ = true;
  impl_->q_solve.close();
  impl_->finished_threads.fetch_add(1);
}

void Pipeline::run_solve() {
  auto logger = log::get("pipeline");
  logger->info("synchronise: no camera drivers in this build, marker frames pass through");
  while (true) {
    auto f = impl_->q_solve.pop(200ms);
    if (!f) {
      if (impl_->q_solve.closed()) break;
      continue;
    }
    const Nanos t0 = monotonic_now_ns();
    (*f)->stamps.synchronised = t0;
    if (!options_.realtime || source_done_) {
      push_waiting(impl_->q_filter, std::move(*f), stopping_);
    } else {
      impl_->q_filter.push(std::move(*f));
    }
    time_stage("solve", t0, monotonic_now_ns());
  }
  impl_->q_filter.close();
  impl_->finished_threads.fetch_add(1);
}

void Pipeline::run_filter() {
  const double rate = config_.markers.rate_hz;
  std::uint64_t version = params_->version();
  LiveParams p = params_->get();
  filter::StreamingMotionFilter filt(skeleton_, rate, filter_params(p));
  std::deque<FramePtr> pending;  // frames pushed into the filter, not yet emitted
  std::int64_t pushed = 0;
  std::vector<double> out(static_cast<std::size_t>(skeleton_.channel_count()));
  bool draining = false;
  auto emit = [&](std::int64_t out_index, Nanos now) {
    // Frames the filter skipped (a shorter L after a parameter change) leave the window.
    while (!pending.empty() && pushed - static_cast<std::int64_t>(pending.size()) < out_index) {
      pending.pop_front();
      impl_->filter_skipped.fetch_add(1, std::memory_order_relaxed);
    }
    if (pending.empty()) return;
    FramePtr f = std::move(pending.front());
    pending.pop_front();
    f->filtered = out;
    f->stamps.filtered = now;
    f->lookahead_s = static_cast<double>(filt.lookahead_frames()) / rate;
    lookahead_s_.store(f->lookahead_s);
    if (draining || !options_.realtime) {
      push_waiting(impl_->q_stretch, std::move(f), stopping_);
    } else {
      impl_->q_stretch.push(std::move(f));
    }
  };
  while (true) {
    auto f = impl_->q_filter.pop(200ms);
    if (!f) {
      if (impl_->q_filter.closed()) break;
      continue;
    }
    const Nanos t0 = monotonic_now_ns();
    if (params_->version() != version) {  // a frame boundary: the new parameters start here
      version = params_->version();
      p = params_->get();
      filt.set_params(filter_params(p));
    }
    std::span<const double> in((*f)->channels);
    pending.push_back(std::move(*f));
    ++pushed;
    if (filt.push(in, out)) emit(filt.output_frame(), monotonic_now_ns());
    time_stage("filter", t0, monotonic_now_ns());
  }
  // End of stream (harness): the last L frames come out with the reflected boundary.
  if (!stopping_) {
    draining = true;
    while (filt.drain(out)) emit(filt.output_frame(), monotonic_now_ns());
  }
  impl_->q_stretch.close();
  impl_->finished_threads.fetch_add(1);
}

void Pipeline::run_stretch() {
  auto logger = log::get("pipeline");
  stretch::StretchSolver solver(skeleton_);
  const auto limbs = limb_constraints(skeleton_);
  std::uint64_t version = ~0ull;
  LiveParams p;
  Eigen::MatrixX3d targets, filtered_pos;
  std::vector<Eigen::Affine3d> global;
  const Nanos render_period = static_cast<Nanos>(
      1e9 / std::max(1.0, std::min(config_.render.fps, config_.markers.rate_hz)));
  Nanos next_render = 0;
  while (true) {
    auto item = impl_->q_stretch.pop(200ms);
    if (!item) {
      if (impl_->q_stretch.closed()) break;
      continue;
    }
    FramePtr f = std::move(*item);
    const Nanos t0 = monotonic_now_ns();
    if (params_->version() != version) {
      version = params_->version();
      p = params_->get();
      stretch::ConstraintSet set;
      const double w = p.constraint_gain / p.laplacian_gain;
      if (w > 0) {
        for (const auto& l : limbs) {
          set.joints.push_back(l.end);
          set.weights.push_back(w);
        }
      }
      if (auto s = solver.set_constraints(set); !s.ok()) {
        logger->error("stretch constraints: {}", s.message);
      }
    }
    filtered_pos = motion::joint_positions(skeleton_, f->filtered);
    targets.resize(static_cast<Eigen::Index>(solver.constraints().joints.size()), 3);
    for (Eigen::Index k = 0; k < targets.rows(); ++k) {
      const auto& l = limbs[static_cast<std::size_t>(k)];
      targets.row(k) = filtered_pos.row(l.anchor) +
                       p.stretch * (filtered_pos.row(l.end) - filtered_pos.row(l.anchor));
    }
    if (auto s = solver.solve(filtered_pos, targets, f->stretched); !s.ok()) {
      f->stretched = filtered_pos;  // never stop the stream on one bad frame
    }
    motion::forward_kinematics(skeleton_, f->filtered, global);
    f->rotations.resize(static_cast<Eigen::Index>(global.size()), 4);
    for (std::size_t j = 0; j < global.size(); ++j) {
      const Eigen::Quaterniond q(global[j].linear());
      f->rotations.row(static_cast<Eigen::Index>(j)) << q.w(), q.x(), q.y(), q.z();
    }
    f->take_channels.resize(static_cast<std::size_t>(impl_->take_skeleton.channel_count()));
    motion::stretched_frame(skeleton_, f->filtered, impl_->take_skeleton, f->stretched,
                            f->take_channels);
    const Nanos t1 = monotonic_now_ns();
    f->stamps.solved = t1;
    // The render branch takes a frame per monitor period, and only when it is idle: a slow
    // render lowers the toon frame rate (reported) instead of queueing frames to drop later.
    const bool render_idle =
        impl_->q_surface.counters().depth == 0 && impl_->q_render.counters().depth == 0;
    if (options_.render && f->stamps.capture >= next_render && !render_idle) {
      impl_->render_deferred.fetch_add(1, std::memory_order_relaxed);
    }
    if (options_.render && f->stamps.capture >= next_render && render_idle) {
      next_render = std::max(next_render + render_period, f->stamps.capture - render_period);
      auto job = std::make_shared<RenderJob>();
      job->index = f->index;
      job->stamps = f->stamps;
      job->filtered = f->filtered;
      job->stretched = f->stretched;
      job->lookahead_s = f->lookahead_s;
      impl_->q_surface.push(std::move(job));
    }
    if (!options_.realtime || source_done_) {
      push_waiting(impl_->q_pose, std::move(f), stopping_);
    } else {
      impl_->q_pose.push(std::move(f));
    }
    time_stage("stretch", t0, t1);
  }
  impl_->q_pose.close();
  impl_->q_surface.close();
  impl_->finished_threads.fetch_add(1);
}

void Pipeline::run_pose_output() {
  std::string json;
  json.reserve(8192);
  char buf[64];
  while (true) {
    auto item = impl_->q_pose.pop(200ms);
    if (!item) {
      if (impl_->q_pose.closed()) break;
      continue;
    }
    FramePtr f = std::move(*item);
    const Nanos t0 = monotonic_now_ns();
    f->stamps.sent = t0;
    if (monitor_) {
      json.clear();
      json += "{\"frame\":";
      json += std::to_string(f->index);
      json += ",\"lookahead_ms\":";
      std::snprintf(buf, sizeof buf, "%.3f", f->lookahead_s * 1e3);
      json += buf;
      const auto& s = f->stamps;
      std::snprintf(buf, sizeof buf, ",\"stamps\":{\"capture\":%lld",
                    static_cast<long long>(s.capture));
      json += buf;
      const std::pair<const char*, Nanos> st[] = {{"receipt", s.receipt},
                                                  {"synchronised", s.synchronised},
                                                  {"filtered", s.filtered},
                                                  {"solved", s.solved},
                                                  {"sent", s.sent}};
      for (const auto& [k, v] : st) {
        std::snprintf(buf, sizeof buf, ",\"%s\":%lld", k, static_cast<long long>(v));
        json += buf;
      }
      json += "},\"joints\":[";
      for (Eigen::Index j = 0; j < f->stretched.rows(); ++j) {
        std::snprintf(buf, sizeof buf, "%s[%.4f,%.4f,%.4f]", j ? "," : "", f->stretched(j, 0),
                      f->stretched(j, 1), f->stretched(j, 2));
        json += buf;
      }
      json += "]}";
      monitor_->publish_event("pose", json);
    }
    if (osc_ && osc_->is_open()) {
      OscPose op;
      op.frame = f->index;
      op.lookahead_s = f->lookahead_s;
      op.stamps = f->stamps;
      op.positions = &f->stretched;
      op.rotations = &f->rotations;
      if (!osc_->send(op)) impl_->osc_errors.fetch_add(1, std::memory_order_relaxed);
    }
    if (recorder_ && recorder_->recording()) {
      auto r = std::make_shared<RecordItem>();
      r->type = RecordType::kPose;
      r->index = f->index;
      r->capture_ns = f->stamps.capture;
      r->channels = std::move(f->take_channels);
      recorder_->submit(std::move(r));
      if (f->markers) {
        auto m = std::make_shared<RecordItem>();
        m->type = RecordType::kMarkers;
        m->index = f->markers->sequence;
        m->capture_ns = f->stamps.capture;
        m->markers = f->markers;
        recorder_->submit(std::move(m));
      }
    }
    const Nanos t1 = monotonic_now_ns();
    impl_->capture_to_sent.add(t0 - f->stamps.capture);
    impl_->added_latency.add(t0 - f->stamps.capture - static_cast<Nanos>(f->lookahead_s * 1e9));
    last_output_ns_.store(t1);
    poses_out_.fetch_add(1, std::memory_order_relaxed);
    time_stage("pose_out", t0, t1);
  }
  impl_->finished_threads.fetch_add(1);
}

void Pipeline::run_surface() {
  auto logger = log::get("pipeline");
  const auto& perf = impl_->performer;
  surface::SkinningOptions so;
  so.method = config_.surface.skinning == "dqs" ? surface::SkinningMethod::kDualQuaternion
                                                : surface::SkinningMethod::kLinear;
  surface::Skinner skinner(perf.skeleton, perf.mesh.V, perf.weights, so);
  logger->info(
      "surface: {} skinning; cage filter and projective colour are not wired in this "
      "build (σ comes from the template's colours)",
      config_.surface.skinning);
  while (true) {
    auto item = impl_->q_surface.pop(200ms);
    if (!item) {
      if (impl_->q_surface.closed()) break;
      continue;
    }
    RenderPtr job = std::move(*item);
    const Nanos t0 = monotonic_now_ns();
    skinner.pose_from_stretched(job->filtered, job->stretched);
    job->mesh.F = perf.mesh.F;
    job->mesh.C = perf.mesh.C;
    skinner.skin(job->mesh.V);
    impl_->q_render.push(std::move(job));
    time_stage("surface", t0, monotonic_now_ns());
  }
  impl_->q_render.close();
  impl_->finished_threads.fetch_add(1);
}

void Pipeline::run_render() {
  auto logger = log::get("render");
  const int W = config_.render.width, H = config_.render.height;
  std::unique_ptr<render::ToonRenderer> renderer;
  try {
    renderer = std::make_unique<render::ToonRenderer>(W, H);  // EGL context: this thread's
    impl_->renderer_name = renderer->gl_renderer();
    logger->info("toon renderer {}x{} on {}", W, H, impl_->renderer_name);
  } catch (const std::exception& e) {
    logger->error("no toon renderer ({}); the toon view shows the skeleton only", e.what());
  }

  // A front view of the performer's walking circle (0.8 m radius, up to ~2.2 m with a jump).
  const auto camera =
      appearance::Camera::look_at("monitor", W, H, 38.0, {0.0, 1.1, 5.2}, {0.0, 0.95, 0.0});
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
    auto item = impl_->q_render.pop(200ms);
    if (!item) {
      if (impl_->q_render.closed()) break;
      continue;
    }
    RenderPtr job = std::move(*item);
    const Nanos t0 = monotonic_now_ns();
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
    if (renderer) {
      try {
        frame = renderer->render_toon(job->mesh, camera);
      } catch (const std::exception& e) {
        impl_->render_errors.fetch_add(1);
        logger->error("render: {}", e.what());
        continue;
      }
    } else {
      frame.create(H, W, CV_8UC3);
      frame.setTo(cv::Scalar(255, 255, 255));
      for (std::size_t j = 1; j < impl_->parents.size(); ++j) {
        const int par = impl_->parents[j];
        auto px = [&](int k) {
          const cv::Point2d q =
              camera.project({job->stretched(k, 0), job->stretched(k, 1), job->stretched(k, 2)});
          return cv::Point(static_cast<int>(q.x), static_cast<int>(q.y));
        };
        cv::line(frame, px(par), px(static_cast<int>(j)), cv::Scalar(160, 60, 30), 6, cv::LINE_AA);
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
  while (true) {
    auto item = impl_->q_toon.pop(200ms);
    if (!item) {
      if (impl_->q_toon.closed()) break;
      continue;
    }
    RenderPtr job = std::move(*item);
    const Nanos t0 = monotonic_now_ns();
    job->stamps.sent = t0;
    if (monitor_) monitor_->publish_jpeg(*job->jpeg);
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
  t.skeleton = impl_->take_skeleton;
  t.frame_time = 1.0 / config_.markers.rate_hz;
  t.marker_labels = impl_->names;
  t.marker_rate_hz = config_.markers.rate_hz;
  t.video_fps = std::min(config_.render.fps, config_.markers.rate_hz);
  t.meta = {{"stage", config_.stage_name},
            {"config_file", config_.file.string()},
            {"params", to_json(params_->get())}};
  return t;
}

std::string Pipeline::skeleton_json() const {
  nlohmann::json j{{"names", impl_->names}, {"parents", impl_->parents}};
  return j.dump();
}

std::uint64_t Pipeline::total_drops() const {
  std::uint64_t d = 0;
  for (auto* q : {&impl_->q_solve, &impl_->q_filter, &impl_->q_stretch, &impl_->q_pose})
    d += q->counters().dropped;
  for (auto* q : {&impl_->q_surface, &impl_->q_render, &impl_->q_toon}) d += q->counters().dropped;
  return d;
}

nlohmann::json Pipeline::status() const {
  nlohmann::json j;
  const Nanos now = monotonic_now_ns();
  const bool flowing = last_output_ns_ > 0 && now - last_output_ns_ < 1'000'000'000;
  j["state"] = !running_ ? "stopped" : flowing ? "running" : "starting";
  j["lookahead_ms"] = lookahead_s_.load() * 1e3;
  j["lookahead_frames"] = static_cast<int>(lookahead_s_.load() * config_.markers.rate_hz + 0.5);
  j["poses_out"] = poses_out_.load();
  j["toon_frames_out"] = toon_out_.load();
  j["filter_skipped_frames"] = impl_->filter_skipped.load();
  j["render_deferred_frames"] = impl_->render_deferred.load();
  j["renderer"] = impl_->renderer_name;
  nlohmann::json devices = nlohmann::json::array();
  devices.push_back({{"name", "sim-performer"},
                     {"kind", "markers"},
                     {"backend", config_.markers.backend},
                     {"state", running_ && !source_done_ ? "streaming" : "closed"},
                     {"fps", impl_->source_fps.load()},
                     {"frames", impl_->source_frames.load()},
                     {"drops", 0},
                     {"errors", 0}});
  j["devices"] = devices;
  nlohmann::json queues = nlohmann::json::array();
  const std::pair<const char*, const BoundedQueue<FramePtr>*> fq[] = {
      {"solve", &impl_->q_solve},
      {"filter", &impl_->q_filter},
      {"stretch", &impl_->q_stretch},
      {"pose_out", &impl_->q_pose}};
  const std::pair<const char*, const BoundedQueue<RenderPtr>*> rq[] = {
      {"surface", &impl_->q_surface}, {"render", &impl_->q_render}, {"toon_out", &impl_->q_toon}};
  auto qjson = [](const char* n, const QueueCounters& c) {
    return nlohmann::json{
        {"name", n},          {"depth", c.depth},     {"capacity", c.capacity},
        {"pushed", c.pushed}, {"dropped", c.dropped}, {"high_water", c.high_water}};
  };
  for (const auto& [n, q] : fq) queues.push_back(qjson(n, q->counters()));
  for (const auto& [n, q] : rq) queues.push_back(qjson(n, q->counters()));
  j["queues"] = queues;
  j["drops"] = total_drops();
  nlohmann::json stages = nlohmann::json::array();
  auto sjson = [](const std::string& n, const LatencySummary& s) {
    return nlohmann::json{{"name", n},          {"count", s.count},     {"p50_ms", s.p50_ms},
                          {"p99_ms", s.p99_ms}, {"p999_ms", s.p999_ms}, {"max_ms", s.max_ms}};
  };
  for (const auto& n : kStages) stages.push_back(sjson(n, impl_->stage_stats.at(n)->summary()));
  stages.push_back(sjson("capture_to_sent", impl_->capture_to_sent.summary()));
  stages.push_back(sjson("added_latency", impl_->added_latency.summary()));
  stages.push_back(sjson("toon_capture_to_sent", impl_->toon_capture_to_sent.summary()));
  j["stages"] = stages;
  return j;
}

std::string Pipeline::metrics() const {
  std::ostringstream m;
  m << "# HELP toonstage_stage_seconds Per-stage processing time (window quantiles).\n"
       "# TYPE toonstage_stage_seconds summary\n";
  auto summary = [&](const std::string& metric, const std::string& label, const LatencySummary& s) {
    for (const auto& [q, v] :
         {std::pair{"0.5", s.p50_ms}, {"0.99", s.p99_ms}, {"0.999", s.p999_ms}})
      m << metric << "{" << label << ",quantile=\"" << q << "\"} " << v * 1e-3 << "\n";
    m << metric << "_sum{" << label << "} " << s.sum_s << "\n";
    m << metric << "_count{" << label << "} " << s.count << "\n";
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
  summary("toonstage_latency_seconds", "path=\"toon\",what=\"capture_to_sent\"",
          impl_->toon_capture_to_sent.summary());
  m << "# HELP toonstage_filter_lookahead_seconds Cartoon filter lookahead L.\n"
       "# TYPE toonstage_filter_lookahead_seconds gauge\n"
       "toonstage_filter_lookahead_seconds "
    << lookahead_s_.load() << "\n";
  m << "# HELP toonstage_queue_dropped_total Frames dropped (oldest first) by a full queue.\n"
       "# TYPE toonstage_queue_dropped_total counter\n";
  const std::pair<const char*, const BoundedQueue<FramePtr>*> fq[] = {
      {"solve", &impl_->q_solve},
      {"filter", &impl_->q_filter},
      {"stretch", &impl_->q_stretch},
      {"pose_out", &impl_->q_pose}};
  const std::pair<const char*, const BoundedQueue<RenderPtr>*> rq[] = {
      {"surface", &impl_->q_surface}, {"render", &impl_->q_render}, {"toon_out", &impl_->q_toon}};
  for (const auto& [n, q] : fq)
    m << "toonstage_queue_dropped_total{queue=\"" << n << "\"} " << q->counters().dropped << "\n";
  for (const auto& [n, q] : rq)
    m << "toonstage_queue_dropped_total{queue=\"" << n << "\"} " << q->counters().dropped << "\n";
  m << "# HELP toonstage_queue_depth Frames waiting in a queue.\n# TYPE toonstage_queue_depth "
       "gauge\n";
  for (const auto& [n, q] : fq)
    m << "toonstage_queue_depth{queue=\"" << n << "\"} " << q->counters().depth << "\n";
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
  m << "# HELP toonstage_device_fps Measured device frame rate.\n# TYPE toonstage_device_fps "
       "gauge\n"
       "toonstage_device_fps{device=\"sim-performer\"} "
    << impl_->source_fps.load() << "\n";
  m << "# HELP toonstage_device_drops_total Frames a device produced that never arrived.\n"
       "# TYPE toonstage_device_drops_total counter\n"
       "toonstage_device_drops_total{device=\"sim-performer\"} 0\n";
  return m.str();
}

}  // namespace toonstage::host
