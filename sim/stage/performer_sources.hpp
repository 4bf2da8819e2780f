#pragma once
// The simulated stage's one model behind every simulated front end: the procedural performer
// (sim/performer) drives the hub emulator through the virtual markers of a marker set, and the
// simulated cameras through photo-real renders (core/render) from calibrated viewpoints.
#include <memory>

#include "core/appearance/camera.hpp"
#include "core/motion/marker_set.hpp"
#include "sim/cameras/sim_camera.hpp"
#include "sim/hub/hub_emulator.hpp"
#include "sim/performer/performer.hpp"

namespace toonstage::sim {

// Seconds on the simulated stage's clock: CLOCK_MONOTONIC since the first call in the process.
// Sim devices that pose the performer on it (the hub emulator's marker model, the sim cameras)
// show the same instant however far apart they were started, as real devices film one actor.
double stage_time_s();

// `model` posed at stage_time_s() instead of the emulator's own stream time (real-time only).
MarkerModel on_stage_clock(MarkerModel model);

// The latency test event: every `interval_s` of stream time (edges at frames k*round(interval_s
// * rate_hz)) the markers toggle between `model` and `model` shifted by `step_m` along x.
MarkerModel with_step(MarkerModel model, double rate_hz, double step_m, double interval_s);

// Virtual markers of `set` (default: the CMU-31 set) on `clip` (metres, looped): the hub
// emulator's marker model. Throws toonstage::Error when the set does not fit the skeleton.
MarkerModel virtual_marker_model(motion::MotionClip clip,
                                 const motion::MarkerSet& set = motion::cmu31_marker_set(),
                                 double metres_per_unit = 1.0);

// `count` cameras on a circle of `radius` m around the stage centre, 1.6 m high, looking at the
// performer's chest (the sim stage's default placement when a camera has no calibration).
std::vector<appearance::Camera> ring_cameras(int count, int width, int height, double radius = 3.5);

// Photo-real frames of the performer posed by `clip` at time t, seen by `camera`. The renderer
// (headless EGL) is created on the sim camera's thread. The camera's size must match the
// camera settings.
// With `stage_clock`, the pose is the one at stage_time_s() when the frame is rendered (the
// instant of exposure) instead of the camera's own time since start.
FrameSourceFactory performer_frame_source(appearance::Camera camera,
                                          std::shared_ptr<const Performer> performer,
                                          std::shared_ptr<const motion::MotionClip> clip,
                                          bool stage_clock = false);

}  // namespace toonstage::sim
