#include "firmware-host/daemon/camera_overlay.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cstdlib>
#include <limits>

namespace toonstage::host {

namespace {

struct Fit {
  double scale, ox, oy;
  int w, h;  // the scaled image's size
};

Fit fit_inside(int iw, int ih, int width, int height) {
  const double s = std::min(static_cast<double>(width) / iw, static_cast<double>(height) / ih);
  Fit f{s, 0, 0, std::max(1, static_cast<int>(std::lround(iw * s))),
        std::max(1, static_cast<int>(std::lround(ih * s)))};
  f.ox = 0.5 * (width - f.w);
  f.oy = 0.5 * (height - f.h);
  return f;
}

}  // namespace

CameraOverlay::CameraOverlay(appearance::Camera model, bool host_clock, std::size_t max_frames)
    : model_(std::move(model)),
      host_clock_(host_clock),
      max_frames_(std::max<std::size_t>(2, max_frames)) {
  model_.validate();
}

appearance::Camera CameraOverlay::render_camera(int width, int height) const {
  const Fit f = fit_inside(model_.width, model_.height, width, height);
  appearance::Camera c = model_;
  c.width = width;
  c.height = height;
  // Pixel centres: u' + 0.5 = s (u + 0.5) + ox, so cx' = s cx + ox + (s − 1)/2, and likewise y.
  c.K(0, 0) *= f.scale;
  c.K(0, 1) *= f.scale;
  c.K(1, 1) *= f.scale;
  c.K(0, 2) = f.scale * model_.K(0, 2) + f.ox + 0.5 * (f.scale - 1.0);
  c.K(1, 2) = f.scale * model_.K(1, 2) + f.oy + 0.5 * (f.scale - 1.0);
  return c;
}

cv::Mat CameraOverlay::background(const stage::CameraFrame& frame, int width, int height) const {
  cv::Mat out(height, width, CV_8UC3, cv::Scalar(0, 0, 0));
  if (frame.image.empty()) return out;
  cv::Mat bgr = frame.image;
  if (bgr.channels() == 1) cv::cvtColor(frame.image, bgr, cv::COLOR_GRAY2BGR);
  // The calibration's image size, not the frame's: a frame of another size would not fit the
  // model; it is stretched to it (the pipeline skips such frames for colour, and says so).
  const Fit f = fit_inside(model_.width, model_.height, width, height);
  const int x = static_cast<int>(std::lround(f.ox)), y = static_cast<int>(std::lround(f.oy));
  const cv::Rect roi(x, y, std::min(f.w, width - x), std::min(f.h, height - y));
  cv::resize(bgr, out(roi), roi.size(), 0, 0, cv::INTER_LINEAR);
  return out;
}

void CameraOverlay::add(const std::shared_ptr<const stage::CameraFrame>& frame) {
  if (!frame || frame->camera != model_.name) return;
  std::lock_guard lock(mutex_);
  frames_.push_back(frame);
  while (frames_.size() > max_frames_) frames_.pop_front();
}

CameraOverlay::Pick CameraOverlay::pick(stage::Nanos capture_ns) {
  std::lock_guard lock(mutex_);
  Pick best;
  if (frames_.empty()) return best;
  std::size_t k = 0;
  stage::Nanos best_d = std::numeric_limits<stage::Nanos>::max();
  for (std::size_t i = 0; i < frames_.size(); ++i) {
    const stage::Nanos d = std::llabs(time_of(*frames_[i]) - capture_ns);
    if (d < best_d) {
      best_d = d;
      k = i;
    }
  }
  best.frame = frames_[k];
  best.offset_ns = time_of(*frames_[k]) - capture_ns;
  // Those before it are of instants the render has passed.
  frames_.erase(frames_.begin(), frames_.begin() + static_cast<std::ptrdiff_t>(k));
  return best;
}

std::size_t CameraOverlay::kept() const {
  std::lock_guard lock(mutex_);
  return frames_.size();
}

}  // namespace toonstage::host
