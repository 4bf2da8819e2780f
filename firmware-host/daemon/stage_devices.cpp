#include "firmware-host/daemon/stage_devices.hpp"

#include <chrono>
#include <thread>

#include "core/appearance/camera.hpp"
#include "core/common/log.hpp"
#include "sim/stage/performer_sources.hpp"

namespace toonstage::host {

sim::PerformerOptions performer_options(const DaemonConfig& c) {
  return sim::performer_options_for_subdivisions(c.performer.subdivisions);
}

MarkerSourceSpec marker_spec(const DaemonConfig& c) {
  MarkerSourceSpec s;
  s.backend = c.markers.backend;
  s.id = "markers";
  s.device = c.markers.device;
  if (!c.markers.file.empty()) s.file = c.resolve(c.markers.file);
  if (!c.markers.marker_set.empty()) s.marker_set = c.resolve(c.markers.marker_set);
  // A file plays at its own rate (a C3D's POINT:RATE, a BVH's Frame Time); rate_hz is the hub's.
  const bool playback = c.markers.backend == "c3d-playback" || c.markers.backend == "bvh-playback";
  s.settings.rate_hz = playback ? 0.0 : c.markers.rate_hz;
  s.loop = c.markers.loop;
  s.emulator.noise_stddev_m = c.markers.noise_mm / 1000.0;
  s.emulator.occlusion_prob = c.markers.dropout;
  s.emulator.default_rate_hz = c.markers.rate_hz;
  s.performer_seconds = c.performer.seconds;
  s.performer_seed = c.performer.seed;
  const auto& f = c.markers.faults;
  auto& plan = s.emulator.faults;
  plan.corrupt_prob = f.corrupt_ratio;
  plan.drop_prob = f.drop_ratio;
  plan.clock_drift_ppm = f.clock_drift_ppm;
  if (f.unplug_every_s > 0) {
    // Generated-frame indices: one unplug per period, for a day of streaming.
    const auto every =
        static_cast<std::uint64_t>(std::max(1.0, f.unplug_every_s * c.markers.rate_hz));
    const auto down = std::chrono::milliseconds(static_cast<long long>(f.unplug_s * 1000.0));
    for (std::uint64_t k = every; k < every * 100000 && plan.unplug.size() < 100000 &&
                                  static_cast<double>(k) < 86400.0 * c.markers.rate_hz;
         k += every)
      plan.unplug.push_back({k, down});
  }
  if (f.long_unplug_every_s > 0) {
    // After the short ones: where both fall on one frame, the emulator takes the last (longer).
    const auto every =
        static_cast<std::uint64_t>(std::max(1.0, f.long_unplug_every_s * c.markers.rate_hz));
    const auto down = std::chrono::milliseconds(static_cast<long long>(f.long_unplug_s * 1000.0));
    for (std::uint64_t k = every;
         plan.unplug.size() < 200000 && static_cast<double>(k) < 86400.0 * c.markers.rate_hz;
         k += every)
      plan.unplug.push_back({k, down});
  }
  plan.absent_at_start = std::chrono::milliseconds(static_cast<long long>(f.absent_s * 1000.0));
  s.step_m = c.performer.step_m;
  s.step_interval_s = c.performer.step_interval_s;
  return s;
}

CameraSpec camera_spec(const DaemonConfig& c, std::size_t i) {
  const auto& cc = c.cameras[i];
  CameraSpec s;
  s.backend = cc.backend;
  s.id = cc.name;
  s.device = cc.device;
  s.settings.width = cc.width;
  s.settings.height = cc.height;
  s.settings.fps = cc.fps;
  drivers::parse_pixel_format(cc.pixel_format, &s.settings.format);  // validated by the loader
  // V4L2 (UVC) cameras have no trigger input: they always run free.
  if (cc.triggered && cc.backend != "v4l2") s.settings.trigger = drivers::CameraTrigger::kHardware;
  s.ring_index = static_cast<int>(i);
  s.ring_count = static_cast<int>(c.cameras.size());
  s.performer_seconds = c.performer.seconds;
  s.performer_seed = c.performer.seed;
  s.performer = performer_options(c);
  if (cc.stall_at_s > 0) {  // a stall: the frames of that window never arrive
    const auto first = static_cast<std::uint64_t>(cc.stall_at_s * cc.fps);
    const auto last = static_cast<std::uint64_t>((cc.stall_at_s + cc.stall_s) * cc.fps);
    for (std::uint64_t q = first; q < last; ++q) s.sim.drop.insert(q);
  }
  return s;
}

SyncSpec sync_spec(const DaemonConfig& c) {
  SyncSpec s;
  s.backend = c.sync.backend;
  s.chip = c.sync.chip;
  s.line = static_cast<unsigned>(c.sync.line);
  s.settings.rate_hz = c.sync.rate_hz;
  return s;
}

nlohmann::json health_json(const drivers::Health& h) {
  nlohmann::json counters = nlohmann::json::object();
  for (const auto& [k, v] : h.counters) counters[k] = v;
  return {{"state", drivers::to_string(h.state)},
          {"fps", h.fps},
          {"frames", h.frames},
          {"drops", h.drops},
          {"duplicates", h.duplicates},
          {"late", h.late},
          {"errors", h.errors},
          {"reconnects", h.reconnects},
          {"last_error", h.last_error},
          {"counters", counters}};
}

nlohmann::json info_json(const drivers::DeviceInfo& d) {
  nlohmann::json details = nlohmann::json::object();
  for (const auto& [k, v] : d.details) details[k] = v;
  return {{"backend", d.backend},
          {"model", d.model},
          {"serial", d.serial},
          {"firmware", d.firmware},
          {"details", details}};
}

StageDevices::StageDevices(const DaemonConfig& config, Options options)
    : config_(config), options_(options) {}

StageDevices::~StageDevices() {
  stop();
}

Status StageDevices::open() {
  auto logger = log::get("devices");
  // Markers: required.
  MarkerSourceSpec mspec = marker_spec(config_);
  mspec.realtime = options_.realtime;
  mspec.max_frames = options_.max_frames;
  if (Status s = make_marker_source(mspec, &markers_); !s) {
    markers_error_ = s.message();
    return s;
  }
  if (Status s = markers_->open(); !s) {
    markers_error_ = s.message();
    // A hub that is not there (yet) is waited for: the stage starts, reports it, and the
    // driver connects when it appears. A wrong one or a missing file stops the start.
    const bool fatal =
        s.code() == Status::Code::kUnsupported || s.code() == Status::Code::kInvalidArgument;
    if (!markers_->waits_for_device() || fatal)
      return {s.code(), "markers (" + config_.markers.backend + "): " + s.message()};
    logger->warn("markers ({}): {}; starting without it, waiting for the hub",
                 config_.markers.backend, s.message());
  }
  for (std::size_t i = 0; options_.cameras && i < config_.cameras.size(); ++i) {
    const auto& cc = config_.cameras[i];
    Camera cam{cc.name, cc.backend, nullptr, {}};
    camera_ids_.push_back(cc.name);
    std::optional<appearance::Camera> model;
    auto spec = camera_spec(config_, i);
    if (!cc.calibration.empty()) {
      try {
        model = appearance::load_camera(config_.resolve(cc.calibration));
        spec.calibration = model;
        if (model->width != cc.width || model->height != cc.height) {
          logger->error(
              "{}: calibration is for {}x{}, the camera sends {}x{} (the camera will "
              "not colour the surface)",
              cc.name, model->width, model->height, cc.width, cc.height);
          model.reset();
        }
      } catch (const std::exception& e) {
        logger->error("{}: calibration: {} (the camera will not colour the surface)", cc.name,
                      e.what());
      }
    } else if (cc.backend == "sim") {
      model = sim::ring_cameras(static_cast<int>(config_.cameras.size()), cc.width, cc.height)[i];
    } else {
      logger->warn("{}: no calibration: its frames are recorded but cannot colour the surface",
                   cc.name);
    }
    models_.push_back(model);
    if (cc.triggered && cc.backend == "v4l2")
      logger->warn("{}: V4L2 cameras have no trigger input; it runs free at {} fps", cc.name,
                   cc.fps);
    Status s = make_camera(spec, &cam.device);
    if (s) s = cam.device->open();
    if (!s) {
      cam.error = s.message();
      logger->error("camera {} ({}): {}; the stage runs without it", cc.name, cc.backend,
                    s.message());
      cam.device.reset();
    }
    cameras_.push_back(std::move(cam));
  }
  if (Status s = make_sync_line(sync_spec(config_), &sync_); !s || !(s = sync_->open())) {
    sync_error_ = s.message();
    logger->error("sync line ({}): {}; cameras run without it", config_.sync.backend, s.message());
    sync_.reset();
  }
  if (const auto& sc = config_.surface.source;
      options_.cameras && sc.backend == "surface-playback") {
    drivers::SurfacePlaybackOptions so;
    so.id = "surface";
    so.folder = config_.resolve(sc.folder);
    so.rate_hz = sc.rate_hz;
    so.loop = sc.loop;
    so.metres_per_unit = sc.metres_per_unit;
    so.realtime = options_.realtime;
    Status s = make_surface_source(sc.backend, so, &surface_);
    if (s) s = surface_->open();
    if (!s) {
      surface_error_ = s.message();
      logger->error("surface source: {}; the toon view shows the template instead", s.message());
      surface_.reset();
    }
  }
  return Status::ok();
}

Status StageDevices::start(Callbacks cb) {
  auto logger = log::get("devices");
  if (!markers_) return {Status::Code::kInvalidArgument, "markers: not open"};
  for (auto& cam : cameras_) {
    if (!cam.device) continue;
    if (Status s = cam.device->start(cb.camera); !s) {
      cam.error = s.message();
      logger->error("camera {}: start: {}", cam.id, s.message());
    }
  }
  if (sync_) {
    // The simulated trigger cable: the sim line's edges expose the triggered sim cameras.
    std::vector<sim::SimCamera*> triggered;
    if (config_.sync.backend == "sim") {
      for (auto& cam : cameras_)
        if (auto* sc = dynamic_cast<sim::SimCamera*>(cam.device.get());
            sc && sc->settings().trigger == drivers::CameraTrigger::kHardware)
          triggered.push_back(sc);
    }
    auto on_pulse = [triggered, user = cb.sync](const stage::SyncPulse& p) {
      if (p.rising)
        for (auto* c : triggered) c->hardware_trigger(p.count, p.edge_time_ns);
      if (user) user(p);
    };
    if (Status s = sync_->start(on_pulse); !s) {
      sync_error_ = s.message();
      logger->error("sync line: start: {}", s.message());
    }
  }
  // Markers last, once every camera shows its first frame: a camera's start-up (an EGL context
  // for a sim camera, stream negotiation for a real one) then never starves the pose path of
  // CPU, and the first poses have cameras to colour them. Bounded: a camera that never sends a
  // frame is reported by its health, not waited for.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  for (auto& cam : cameras_) {
    while (cam.device && cam.error.empty() && cam.device->health().frames == 0 &&
           std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (surface_) {
    if (Status s = surface_->start(cb.surface); !s) {
      surface_error_ = s.message();
      logger->error("surface source: start: {}", s.message());
    }
  }
  if (Status s = markers_->start(cb.markers); !s) {
    markers_error_ = s.message();
    return {s.code(), "markers: start: " + s.message()};
  }
  started_ = true;
  return Status::ok();
}

void StageDevices::stop() {
  // Markers first (the pose path's source), then the sync line (no more triggers), cameras.
  const auto t0 = std::chrono::steady_clock::now();
  if (markers_) {
    markers_->stop();
    markers_->close();
  }
  const auto t1 = std::chrono::steady_clock::now();
  if (sync_) {
    sync_->stop();
    sync_->close();
  }
  if (surface_) {
    surface_->stop();
    surface_->close();
  }
  const auto t2 = std::chrono::steady_clock::now();
  for (auto& cam : cameras_) {
    if (!cam.device) continue;
    cam.device->stop();
    cam.device->close();
  }
  if (started_) {
    const auto ms = [](auto a, auto b) {
      return std::chrono::duration<double, std::milli>(b - a).count();
    };
    log::get("devices")->info("stopped: markers {:.0f} ms, sync {:.0f} ms, cameras {:.0f} ms",
                              ms(t0, t1), ms(t1, t2), ms(t2, std::chrono::steady_clock::now()));
  }
  started_ = false;
}

nlohmann::json StageDevices::status() const {
  nlohmann::json out = nlohmann::json::array();
  auto entry = [](const std::string& name, const char* kind, const std::string& backend,
                  const drivers::Health* h, const drivers::DeviceInfo* info,
                  const std::string& error) {
    nlohmann::json d = {{"name", name}, {"kind", kind}, {"backend", backend}};
    if (h) {
      d.update(health_json(*h));
    } else {
      d.update({{"state", "failed"},
                {"fps", 0.0},
                {"frames", 0},
                {"drops", 0},
                {"errors", 1},
                {"last_error", error}});
    }
    if (info) d["info"] = info_json(*info);
    return d;
  };
  if (markers_) {
    const auto h = markers_->health();
    const auto i = markers_->info();
    auto d = entry("markers", "markers", config_.markers.backend, &h, &i, markers_error_);
    if (markers_->waits_for_device()) {
      // The hub's link, in words an operator reads on the monitor page.
      const bool up =
          h.state == drivers::DeviceState::kStreaming || h.state == drivers::DeviceState::kOpen;
      d["connected"] = up;
      if (!up) d["waiting"] = "waiting for the hub";
    }
    out.push_back(std::move(d));
  } else {
    out.push_back(
        entry("markers", "markers", config_.markers.backend, nullptr, nullptr, markers_error_));
  }
  for (const auto& cam : cameras_) {
    if (cam.device) {
      const auto h = cam.device->health();
      const auto i = cam.device->info();
      out.push_back(entry(cam.id, "camera", cam.backend, &h, &i, cam.error));
    } else {
      out.push_back(entry(cam.id, "camera", cam.backend, nullptr, nullptr, cam.error));
    }
  }
  if (sync_) {
    const auto h = sync_->health();
    const auto i = sync_->info();
    out.push_back(entry("sync", "sync", config_.sync.backend, &h, &i, sync_error_));
  } else {
    out.push_back(entry("sync", "sync", config_.sync.backend, nullptr, nullptr, sync_error_));
  }
  if (surface_) {
    const auto h = surface_->health();
    const auto i = surface_->info();
    out.push_back(entry("surface", "surface", "surface-playback", &h, &i, surface_error_));
  } else if (!surface_error_.empty()) {
    out.push_back(
        entry("surface", "surface", "surface-playback", nullptr, nullptr, surface_error_));
  }
  return out;
}

double StageDevices::marker_rate_hz() const {
  if (markers_) {
    const auto info = markers_->info();
    if (auto it = info.details.find("rate_hz"); it != info.details.end()) {
      try {
        const double r = std::stod(it->second);
        if (r > 0) return r;
      } catch (const std::exception&) {
      }
    }
  }
  return config_.markers.rate_hz;
}

std::vector<std::string> StageDevices::marker_labels() const {
  return markers_ ? markers_->labels() : std::vector<std::string>{};
}

const drivers::SkeletalStream* StageDevices::skeletal() const {
  return markers_ ? markers_->skeletal() : nullptr;
}

bool StageDevices::markers_finished() const {
  return markers_ && markers_->finished();
}

std::vector<StageDevices::Counts> StageDevices::counts() const {
  std::vector<Counts> out;
  auto add = [&](const std::string& name, const drivers::Health& h) {
    out.push_back({name, h.fps, h.frames, h.drops, h.errors, h.reconnects});
  };
  if (markers_) add("markers", markers_->health());
  for (const auto& cam : cameras_)
    if (cam.device) add(cam.id, cam.device->health());
  if (sync_) add("sync", sync_->health());
  if (surface_) add("surface", surface_->health());
  return out;
}

}  // namespace toonstage::host
