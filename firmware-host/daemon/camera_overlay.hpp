#pragma once
// `render.view: CAMERA` (the paper's Fig. 12 look, on set): the toon figure drawn from a
// calibrated stage camera's pose over that camera's own image of the figure's instant.
//
// The camera's frames are kept from the driver callback until the render has passed their
// instant: the render works L (the lookahead) plus its queue behind capture, so the frame it
// wants is a few frames old when it asks, never the newest. Each render picks the kept frame
// nearest its capture time and states the difference (the toon event's `view_offset_ms`).
#include "core/appearance/camera.hpp"
#include "core/stage/frames.hpp"

#include <opencv2/core.hpp>

#include <cstddef>
#include <deque>
#include <memory>
#include <mutex>
#include <string>

namespace toonstage::host {

class CameraOverlay {
 public:
  // `model`: the camera's calibration (its image size is the frames'). `host_clock`: the
  // camera's timestamps are CLOCK_MONOTONIC (simulated, V4L2), else its frames are placed in
  // time by their host receipt (a GigE camera's own clock). Throws Error for an unusable model.
  CameraOverlay(appearance::Camera model, bool host_clock, std::size_t max_frames = 32);

  const std::string& camera() const { return model_.name; }

  // The figure's camera for a width x height output: the camera's image fitted inside it (scaled
  // by the same factor on both axes, centred: letterboxed or pillarboxed), the intrinsics scaled
  // and shifted with it. `background()` places the image the same way.
  appearance::Camera render_camera(int width, int height) const;
  // The camera image letterboxed into width x height (CV_8UC3 BGR; bars black).
  cv::Mat background(const stage::CameraFrame& frame, int width, int height) const;

  // Keeps a frame if it is this camera's (others are ignored). Thread-safe; never waits long.
  void add(const std::shared_ptr<const stage::CameraFrame>& frame);

  struct Pick {
    std::shared_ptr<const stage::CameraFrame> frame;  // null: no frame of this camera yet
    stage::Nanos offset_ns = 0;                       // the frame's time − the asked time
  };
  // The kept frame nearest `capture_ns`; frames older than it are dropped (the render asks in
  // capture order). Thread-safe.
  Pick pick(stage::Nanos capture_ns);

  std::size_t kept() const;

 private:
  stage::Nanos time_of(const stage::CameraFrame& f) const {
    return host_clock_ ? static_cast<stage::Nanos>(f.device_time_ns) : f.host_receipt_ns;
  }

  appearance::Camera model_;
  bool host_clock_;
  std::size_t max_frames_;
  mutable std::mutex mutex_;
  std::deque<std::shared_ptr<const stage::CameraFrame>> frames_;  // in arrival order
};

}  // namespace toonstage::host
