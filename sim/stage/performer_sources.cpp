#include "sim/stage/performer_sources.hpp"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <numbers>

#include "core/render/toon_renderer.hpp"
#include "core/surface/skinning.hpp"

namespace toonstage::sim {

double stage_time_s() {
  static const stage::Nanos epoch = stage::monotonic_now_ns();
  return static_cast<double>(stage::monotonic_now_ns() - epoch) * 1e-9;
}

MarkerModel on_stage_clock(MarkerModel model) {
  (void)stage_time_s();  // the epoch is when the first device is made, not its first frame
  return [model = std::move(model)](double, std::vector<stage::Marker>& out) {
    model(stage_time_s(), out);
  };
}

MarkerModel with_step(MarkerModel model, double rate_hz, double step_m, double interval_s) {
  const auto frames = static_cast<long long>(std::max(1.0, std::round(interval_s * rate_hz)));
  return [model = std::move(model), rate_hz, step_m, frames](double t,
                                                             std::vector<stage::Marker>& out) {
    model(t, out);
    const auto i = static_cast<long long>(std::llround(t * rate_hz));
    if ((i / frames) % 2 == 1)
      for (auto& m : out) m.position.x() += static_cast<float>(step_m);
  };
}

MarkerModel virtual_marker_model(motion::MotionClip clip, const motion::MarkerSet& set,
                                 double metres_per_unit) {
  auto shared = std::make_shared<const motion::MotionClip>(std::move(clip));
  // The binding keeps a pointer to the skeleton: bind against the shared copy.
  auto binding = std::make_shared<const motion::MarkerBinding>(
      motion::bind_marker_set(set, shared->skeleton, metres_per_unit));
  return [shared, binding, metres_per_unit](double t, std::vector<stage::Marker>& out) {
    const auto& c = *shared;
    out.clear();
    if (c.frame_count() == 0) return;
    const auto f =
        static_cast<int>(static_cast<long long>(std::floor(t * c.rate())) % c.frame_count());
    const Eigen::MatrixX3d v = motion::virtual_markers(*binding, c.frame(f));
    out.resize(static_cast<std::size_t>(v.rows()));
    for (Eigen::Index m = 0; m < v.rows(); ++m) {
      out[static_cast<std::size_t>(m)].id = static_cast<std::uint32_t>(m);
      out[static_cast<std::size_t>(m)].position =
          (v.row(m).transpose() * metres_per_unit).cast<float>();
    }
  };
}

std::vector<appearance::Camera> ring_cameras(int count, int width, int height, double radius) {
  std::vector<appearance::Camera> out;
  for (int i = 0; i < count; ++i) {
    const double a = 2.0 * std::numbers::pi * i / std::max(1, count) + 0.3;
    out.push_back(appearance::Camera::look_at("cam" + std::to_string(i), width, height, 50.0,
                                              {radius * std::cos(a), 1.6, radius * std::sin(a)},
                                              {0, 1.0, 0}));
  }
  return out;
}

namespace {

class PerformerSource final : public FrameSource {
 public:
  PerformerSource(appearance::Camera camera, std::shared_ptr<const Performer> p,
                  std::shared_ptr<const motion::MotionClip> clip, bool stage_clock)
      : stage_clock_(stage_clock),
        camera_(std::move(camera)),
        performer_(std::move(p)),
        clip_(std::move(clip)),
        renderer_(camera_.width, camera_.height),
        skinner_(performer_->skeleton, performer_->mesh.V, performer_->weights),
        mesh_(performer_->mesh) {}

  Status render(double t, std::uint64_t, cv::Mat& bgr) override {
    if (stage_clock_) t = stage_time_s();
    if (clip_->frame_count() == 0) return {Status::Code::kInvalidArgument, "empty performer clip"};
    const auto f = static_cast<int>(static_cast<long long>(std::floor(t * clip_->rate())) %
                                    clip_->frame_count());
    skinner_.pose_from_frame(clip_->frame(f));
    skinner_.skin(mesh_.V);
    try {
      bgr = renderer_.render_colour(mesh_, camera_);
    } catch (const std::exception& e) {
      return {Status::Code::kInternal, e.what()};
    }
    return Status::ok();
  }

 private:
  bool stage_clock_;
  appearance::Camera camera_;
  std::shared_ptr<const Performer> performer_;
  std::shared_ptr<const motion::MotionClip> clip_;
  render::ToonRenderer renderer_;
  surface::Skinner skinner_;
  surface::TriMesh mesh_;
};

}  // namespace

FrameSourceFactory performer_frame_source(appearance::Camera camera,
                                          std::shared_ptr<const Performer> performer,
                                          std::shared_ptr<const motion::MotionClip> clip,
                                          bool stage_clock) {
  if (stage_clock) (void)stage_time_s();
  return [camera, performer, clip,
          stage_clock](const drivers::CameraSettings& s) -> std::unique_ptr<FrameSource> {
    appearance::Camera c = camera;
    if (c.width != s.width || c.height != s.height) {  // keep the field of view, scale intrinsics
      const double sx = static_cast<double>(s.width) / c.width,
                   sy = static_cast<double>(s.height) / c.height;
      c.K(0, 0) *= sx;
      c.K(0, 2) *= sx;
      c.K(1, 1) *= sy;
      c.K(1, 2) *= sy;
      c.width = s.width;
      c.height = s.height;
    }
    try {
      return std::make_unique<PerformerSource>(c, performer, clip, stage_clock);
    } catch (const std::exception&) {
      return nullptr;  // no EGL here: the sim camera reports the failure
    }
  };
}

}  // namespace toonstage::sim
