#include "sim/stage/sim_devices.hpp"

#include <map>
#include <mutex>
#include <stdexcept>
#include <tuple>

#include "core/motion/marker_set.hpp"
#include "drivers/markers/hub/hub_source.hpp"
#include "sim/stage/performer_sources.hpp"

namespace toonstage::sim {
namespace {

// The performer and its motion are built once per process (per options) and shared by every
// sim device.
std::shared_ptr<const Performer> shared_performer(const PerformerOptions& o) {
  static std::mutex m;
  static std::map<std::tuple<int, double, double, int>, std::shared_ptr<const Performer>> cache;
  std::lock_guard lock(m);
  auto& p = cache[{o.target_vertices, o.blend, o.weight_falloff, o.max_influences}];
  if (!p) p = std::make_shared<const Performer>(make_performer(o));
  return p;
}
std::shared_ptr<const motion::MotionClip> shared_motion(double seconds, std::uint32_t seed) {
  static std::mutex m;
  static std::map<std::pair<double, std::uint32_t>, std::shared_ptr<const motion::MotionClip>>
      cache;
  std::lock_guard lock(m);
  auto& c = cache[{seconds, seed}];
  if (!c) c = std::make_shared<const motion::MotionClip>(performer_motion(seconds, 120.0, seed));
  return c;
}

}  // namespace

Status make_emulated_hub(const EmulatedHubSpec& spec, std::unique_ptr<drivers::MarkerSource>* out) {
  drivers::HubSourceOptions ho;
  ho.id = spec.id;
  ho.backend = "hub-emulator";
  ho.settings = spec.settings;
  HubEmulatorOptions eo = spec.emulator;
  eo.realtime = eo.realtime && spec.realtime;
  if (spec.max_frames > 0) eo.max_frames = spec.max_frames;
  if (!eo.markers) {
    try {
      const motion::MarkerSet set = spec.marker_set.empty()
                                        ? motion::cmu31_marker_set()
                                        : motion::load_marker_set(spec.marker_set);
      eo.markers =
          virtual_marker_model(*shared_motion(spec.performer_seconds, spec.performer_seed), set);
      const bool stage_clock = spec.stage_clock && eo.realtime;
      if (stage_clock) eo.markers = on_stage_clock(std::move(eo.markers));
      if (!spec.loop) {  // one clip, on the clock that poses it
        const double end = spec.performer_seconds;
        eo.stop_when =
            stage_clock
                ? HubEmulatorOptions::StopWhen([end](double) { return stage_time_s() >= end; })
                : [end](double t) { return t >= end; };
      }
    } catch (const std::exception& e) {
      return {Status::Code::kInvalidArgument, spec.id + ": marker set: " + e.what()};
    }
  }
  if (spec.step_m != 0.0) {
    eo.markers = with_step(std::move(eo.markers),
                           spec.settings.rate_hz > 0 ? spec.settings.rate_hz : eo.default_rate_hz,
                           spec.step_m, spec.step_interval_s);
  }
  auto emulator = std::make_shared<HubEmulator>(std::move(eo));
  *out = std::make_unique<drivers::HubMarkerSource>(make_emulator_transport(emulator), ho);
  return Status::ok();
}

Status make_sim_camera(const SimCameraSpec& spec, std::unique_ptr<drivers::CameraDevice>* out) {
  SimCameraOptions o = spec.sim;
  o.id = spec.id;
  o.settings = spec.settings;
  if (spec.test_pattern) {
    o.source = test_pattern_source();
  } else {
    appearance::Camera view;
    if (spec.calibration) {
      view = *spec.calibration;
    } else {
      const auto ring = ring_cameras(std::max(spec.ring_count, spec.ring_index + 1),
                                     spec.settings.width, spec.settings.height);
      view = ring[static_cast<std::size_t>(std::max(0, spec.ring_index))];
    }
    try {
      o.source = performer_frame_source(view, shared_performer(spec.performer),
                                        shared_motion(spec.performer_seconds, spec.performer_seed),
                                        spec.stage_clock);
    } catch (const std::invalid_argument& e) {
      return {Status::Code::kInvalidArgument, spec.id + ": performer: " + e.what()};
    }
  }
  *out = std::make_unique<SimCamera>(std::move(o));
  return Status::ok();
}

Status make_sim_sync(const SimSyncSpec& spec, std::unique_ptr<drivers::SyncLine>* out) {
  drivers::GpioSyncOptions o;
  o.id = spec.id;
  o.chip = spec.chip;
  o.line = spec.line;
  o.settings = spec.settings;
  *out = make_sim_sync_line(o, spec.sim);
  return Status::ok();
}

std::vector<drivers::BackendInfo> backends() {
  return {{"markers", "hub-emulator", true, true},
          {"cameras", "sim", true, true},
          {"sync", "sim", true, true}};
}

}  // namespace toonstage::sim
