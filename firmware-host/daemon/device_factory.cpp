#include "firmware-host/daemon/device_factory.hpp"

#include "drivers/factory/device_factory.hpp"
#include "sim/stage/sim_devices.hpp"

namespace toonstage::host {
namespace {

bool simulated(const std::string& device_class, const std::string& name) {
  for (const auto& b : sim::backends())
    if (b.device_class == device_class && b.name == name) return true;
  return false;
}

// "a, b, c" of every backend of the class (the real ones first).
std::string names(const std::string& device_class) {
  std::string out;
  for (const auto& b : backends()) {
    if (b.device_class != device_class) continue;
    if (!out.empty()) out += ", ";
    out += b.name;
  }
  return out;
}

Status unknown(const std::string& id, const std::string& device_class, const char* what,
               const std::string& backend) {
  return {Status::Code::kInvalidArgument,
          id + ": unknown " + what + " backend '" + backend + "' (" + names(device_class) + ")"};
}

}  // namespace

Status make_marker_source(const MarkerSourceSpec& spec,
                          std::unique_ptr<drivers::MarkerSource>* out) {
  if (simulated("markers", spec.backend)) {
    sim::EmulatedHubSpec s;
    s.id = spec.id;
    s.settings = spec.settings;
    s.marker_set = spec.marker_set;
    s.loop = spec.loop;
    s.realtime = spec.realtime;
    s.max_frames = spec.max_frames;
    s.emulator = spec.emulator;
    s.performer_seconds = spec.performer_seconds;
    s.performer_seed = spec.performer_seed;
    s.stage_clock = spec.stage_clock;
    s.step_m = spec.step_m;
    s.step_interval_s = spec.step_interval_s;
    return sim::make_emulated_hub(s, out);
  }
  if (drivers::is_backend("markers", spec.backend)) {
    drivers::MarkerSourceSpec s;
    s.backend = spec.backend;
    s.id = spec.id;
    s.settings = spec.settings;
    s.device = spec.device;
    s.file = spec.file;
    s.loop = spec.loop;
    s.realtime = spec.realtime;
    s.max_frames = spec.max_frames;
    return drivers::make_marker_source(s, out);
  }
  return unknown(spec.id, "markers", "marker", spec.backend);
}

Status make_camera(const CameraSpec& spec, std::unique_ptr<drivers::CameraDevice>* out) {
  if (simulated("cameras", spec.backend)) {
    sim::SimCameraSpec s;
    s.id = spec.id;
    s.settings = spec.settings;
    s.sim = spec.sim;
    s.ring_index = spec.ring_index;
    s.ring_count = spec.ring_count;
    s.calibration = spec.calibration;
    s.test_pattern = spec.test_pattern;
    s.performer_seconds = spec.performer_seconds;
    s.performer_seed = spec.performer_seed;
    s.performer = spec.performer;
    s.stage_clock = spec.stage_clock;
    return sim::make_sim_camera(s, out);
  }
  if (drivers::is_backend("cameras", spec.backend)) {
    drivers::CameraSpec s;
    s.backend = spec.backend;
    s.id = spec.id;
    s.device = spec.device;
    s.settings = spec.settings;
    return drivers::make_camera(s, out);
  }
  return unknown(spec.id, "cameras", "camera", spec.backend);
}

Status make_sync_line(const SyncSpec& spec, std::unique_ptr<drivers::SyncLine>* out) {
  if (simulated("sync", spec.backend)) {
    sim::SimSyncSpec s;
    s.id = spec.id;
    s.chip = spec.chip;
    s.line = spec.line;
    s.settings = spec.settings;
    s.sim = spec.sim;
    return sim::make_sim_sync(s, out);
  }
  if (drivers::is_backend("sync", spec.backend)) {
    drivers::SyncSpec s;
    s.backend = spec.backend;
    s.id = spec.id;
    s.chip = spec.chip;
    s.line = spec.line;
    s.settings = spec.settings;
    return drivers::make_sync_line(s, out);
  }
  return unknown(spec.id, "sync", "sync", spec.backend);
}

Status make_surface_source(const std::string& backend,
                           const drivers::SurfacePlaybackOptions& options,
                           std::unique_ptr<drivers::SurfaceSource>* out) {
  return drivers::make_surface_source(backend, options, out);  // no simulated backend: a file is
                                                               // its own simulation
}

std::vector<drivers::BackendInfo> backends() {
  const auto real = drivers::backends();
  const auto simulated = sim::backends();
  std::vector<drivers::BackendInfo> out;
  for (const char* c : {"markers", "cameras", "sync", "surface"}) {
    for (const auto& b : real)
      if (b.device_class == c) out.push_back(b);
    for (const auto& b : simulated)
      if (b.device_class == c) out.push_back(b);
  }
  return out;
}

}  // namespace toonstage::host
