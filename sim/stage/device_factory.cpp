#include "sim/stage/device_factory.hpp"

#include <stdexcept>
#include <tuple>

#include "sim/stage/performer_sources.hpp"
#ifdef TOONSTAGE_HAVE_LIBUSB
#include "drivers/markers/hub/usb_transport.hpp"
#endif
#ifdef TOONSTAGE_HAVE_V4L2
#include "drivers/cameras/v4l2/v4l2_camera.hpp"
#endif
#ifdef TOONSTAGE_HAVE_ARAVIS
#include "drivers/cameras/aravis/aravis_camera.hpp"
#endif

namespace toonstage::sim {
namespace {

Status not_built(const std::string& backend, const char* option) {
  return {Status::Code::kUnsupported,
          "backend '" + backend + "' is not compiled in (configure with -D" + option + "=ON)"};
}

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

Status make_marker_source(const MarkerSourceSpec& spec,
                          std::unique_ptr<drivers::MarkerSource>* out) {
  drivers::HubSourceOptions ho;
  ho.id = spec.id;
  ho.backend = spec.backend;
  ho.settings = spec.settings;
  if (spec.backend == "hub-emulator") {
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
  if (spec.backend == "usb-hub") {
    if (!spec.device.empty() && spec.device.front() == '/') {
      *out = std::make_unique<drivers::HubMarkerSource>(
          std::make_unique<drivers::hub::FdTransport>(drivers::hub::serial_opener(spec.device),
                                                      "serial " + spec.device),
          ho);
      return Status::ok();
    }
#ifdef TOONSTAGE_HAVE_LIBUSB
    drivers::hub::UsbHubOptions uo;
    if (!drivers::hub::parse_usb_device_spec(spec.device, &uo))
      return {Status::Code::kInvalidArgument,
              spec.id + ": device '" + spec.device +
                  "' is neither VID:PID (hex), a serial number nor a tty path"};
    *out = std::make_unique<drivers::HubMarkerSource>(
        std::make_unique<drivers::hub::UsbTransport>(uo,
                                                     drivers::hub::make_libusb_api(uo.vid, uo.pid)),
        ho);
    return Status::ok();
#else
    return not_built(spec.backend, "TOONSTAGE_WITH_LIBUSB");
#endif
  }
  if (spec.backend == "c3d-playback" || spec.backend == "bvh-playback") {
    drivers::PlaybackOptions po;
    po.id = spec.id;
    po.backend = spec.backend;
    po.file = spec.file;
    po.loop = spec.loop;
    po.realtime = spec.realtime;
    po.max_frames = spec.max_frames;
    auto src = std::make_unique<drivers::PlaybackMarkerSource>(po);
    drivers::MarkerSettings st = spec.settings;
    st.trigger = drivers::MarkerTrigger::kFreeRun;
    if (Status s = src->configure(st); !s) return s;
    *out = std::move(src);
    return Status::ok();
  }
  return {Status::Code::kInvalidArgument,
          spec.id + ": unknown marker backend '" + spec.backend +
              "' (usb-hub, hub-emulator, c3d-playback, bvh-playback)"};
}

Status make_camera(const CameraSpec& spec, std::unique_ptr<drivers::CameraDevice>* out) {
  if (spec.backend == "sim") {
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
        o.source = performer_frame_source(
            view, shared_performer(spec.performer),
            shared_motion(spec.performer_seconds, spec.performer_seed), spec.stage_clock);
      } catch (const std::invalid_argument& e) {
        return {Status::Code::kInvalidArgument, spec.id + ": performer: " + e.what()};
      }
    }
    *out = std::make_unique<SimCamera>(std::move(o));
    return Status::ok();
  }
  if (spec.backend == "v4l2") {
#ifdef TOONSTAGE_HAVE_V4L2
    drivers::V4l2Options o;
    o.id = spec.id;
    o.device = spec.device.empty() ? "/dev/video0" : spec.device;
    o.settings = spec.settings;
    *out = std::make_unique<drivers::V4l2Camera>(o);
    return Status::ok();
#else
    return not_built(spec.backend, "TOONSTAGE_WITH_V4L2");
#endif
  }
  if (spec.backend == "aravis") {
#ifdef TOONSTAGE_HAVE_ARAVIS
    drivers::AravisOptions o;
    o.id = spec.id;
    o.device = spec.device;
    o.settings = spec.settings;
    *out = std::make_unique<drivers::AravisCamera>(o);
    return Status::ok();
#else
    return not_built(spec.backend, "TOONSTAGE_WITH_ARAVIS");
#endif
  }
  return {Status::Code::kInvalidArgument,
          spec.id + ": unknown camera backend '" + spec.backend + "' (v4l2, aravis, sim)"};
}

Status make_sync_line(const SyncSpec& spec, std::unique_ptr<drivers::SyncLine>* out) {
  drivers::GpioSyncOptions o;
  o.id = spec.id;
  o.chip = spec.chip;
  o.line = spec.line;
  o.settings = spec.settings;
  if (spec.backend == "sim") {
    *out = make_sim_sync_line(o, spec.sim);
    return Status::ok();
  }
  if (spec.backend == "gpiod") {
    auto api = drivers::make_libgpiod_line();
    if (!api) return not_built(spec.backend, "TOONSTAGE_WITH_GPIOD");
    *out = std::make_unique<drivers::GpioSyncLine>(o, std::move(api));
    return Status::ok();
  }
  return {Status::Code::kInvalidArgument,
          spec.id + ": unknown sync backend '" + spec.backend + "' (gpiod, sim)"};
}

std::vector<BackendInfo> backends() {
  bool usb = false, v4l2 = false, aravis = false;
#ifdef TOONSTAGE_HAVE_LIBUSB
  usb = true;
#endif
#ifdef TOONSTAGE_HAVE_V4L2
  v4l2 = true;
#endif
#ifdef TOONSTAGE_HAVE_ARAVIS
  aravis = true;
#endif
  const bool gpiod = drivers::make_libgpiod_line() != nullptr;
  return {{"markers", "usb-hub", usb, false},
          {"markers", "hub-emulator", true, true},
          {"markers", "c3d-playback", true, false},
          {"markers", "bvh-playback", true, false},
          {"cameras", "v4l2", v4l2, false},
          {"cameras", "aravis", aravis, false},
          {"cameras", "sim", true, true},
          {"sync", "gpiod", gpiod, false},
          {"sync", "sim", true, true}};
}

}  // namespace toonstage::sim
